<!-- Witkin & Kass's Luxo lamp, planar: a base, two arm links and a head, three motorized hinges, and a
     root that slides in x and z and turns about y. About 0.5 m tall. The base frame is at the middle of
     its underside, so q = 0 for the root puts the lamp standing on the floor at the origin. -->
<mujoco model="luxo">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81" timestep="0.0005"/>
  <worldbody>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="base">
      <joint name="root_x" type="slide" axis="1 0 0"/>
      <joint name="root_z" type="slide" axis="0 0 1"/>
      <joint name="root_pitch" type="hinge" axis="0 1 0"/>
      <inertial pos="0 0 0.02" mass="1.0" diaginertia="0.0035 0.0035 0.0035"/>
      <geom type="box" pos="0 0 0.02" size="0.1 0.06 0.02" mass="0" rgba="0.9 0.9 0.9 1"/>
      <body name="lower_arm" pos="0 0 0.04">
        <joint name="hip" type="hinge" axis="0 1 0" range="-1.5 1.5"/>
        <inertial pos="0 0 0.1" mass="0.2" diaginertia="0.0007 0.0007 0.0001"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.012" mass="0" rgba="0.9 0.9 0.9 1"/>
        <body name="upper_arm" pos="0 0 0.2">
          <joint name="elbow" type="hinge" axis="0 1 0" range="-2.6 0.5"/>
          <inertial pos="0 0 0.1" mass="0.2" diaginertia="0.0007 0.0007 0.0001"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.012" mass="0" rgba="0.9 0.9 0.9 1"/>
          <body name="head" pos="0 0 0.2">
            <joint name="neck" type="hinge" axis="0 1 0" range="-1.5 2.5"/>
            <inertial pos="0.04 0 0" mass="0.3" diaginertia="0.0004 0.0004 0.0004"/>
            <geom type="cylinder" fromto="0 0 0 0.08 0 0" size="0.04" mass="0" rgba="0.9 0.9 0.9 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="hip" joint="hip" ctrlrange="-40 40"/>
    <motor name="elbow" joint="elbow" ctrlrange="-40 40"/>
    <motor name="neck" joint="neck" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
