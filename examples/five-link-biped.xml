<!-- Kelly's five-link biped (M. Kelly 2017, "An Introduction to Trajectory Optimization", and its code,
     MatthewPeterKelly/OptimTraj demo/fiveLinkBiped/getPhysicalParameters.m: the robot RABBIT of
     Westervelt, Grizzle and Koditschek 2003). Planar, in the x-z plane, x forward; single stance: the
     stance foot is the root, pinned to the world at the origin by a passive ankle (Kelly's stance-ankle
     motor is disabled). Links: tibia 3.2 kg, 0.4 m, 0.93 kg m^2; femur 6.8 kg, 0.4 m, 1.08 kg m^2; torso
     20 kg, 0.625 m, 2.22 kg m^2 (inertias about the link COM). COMs (Kelly's c, from the hip-side joint of
     each leg link; the torso's from its top end): tibia 0.128 m below the knee, femur 0.163 m below the hip,
     torso 0.2 m below its top (0.425 m above the hip).

     The hinges turn about -y, so a positive angle leans a link back (towards -x), as Kelly's angles do; each
     joint angle is the relative angle of Kelly's absolute ones (ankle q1, stance knee q2 - q1, stance hip
     q3 - q2, swing hip q4 - q3, swing knee q5 - q4) and each motor (gear 1, |u| <= 100 N m) is Kelly's u2..u5.
     Mirrored bodies have the same frame relative to their link (z from the foot towards the hip), so
     the heel strike's relabel is derived from the names (stance_* <-> swing_*). The geoms are for looking
     only (no collisions: the two legs swing through one plane); the swing foot's floor clearance is a
     constraint of the scene. The knees do not hyperextend (Kelly's path constraint): their ranges. -->
<mujoco model="five-link-biped">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81" timestep="0.001"/>
  <default>
    <geom contype="0" conaffinity="0" mass="0"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="2 1 0.1" rgba="0.8 0.8 0.8 1"/>
    <body name="stance_tibia">
      <joint name="stance_ankle" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 0.272" mass="3.2" diaginertia="0.93 0.93 0.01"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.02" rgba="0.2 0.4 0.8 1"/>
      <body name="stance_femur" pos="0 0 0.4">
        <joint name="stance_knee" type="hinge" axis="0 -1 0" range="0 2.5"/>
        <inertial pos="0 0 0.237" mass="6.8" diaginertia="1.08 1.08 0.01"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.03" rgba="0.2 0.4 0.8 1"/>
        <body name="torso" pos="0 0 0.4">
          <joint name="stance_hip" type="hinge" axis="0 -1 0"/>
          <inertial pos="0 0 0.425" mass="20" diaginertia="2.22 2.22 0.01"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.625" size="0.05" rgba="0.5 0.5 0.5 1"/>
          <body name="swing_femur">
            <joint name="swing_hip" type="hinge" axis="0 -1 0"/>
            <inertial pos="0 0 -0.163" mass="6.8" diaginertia="1.08 1.08 0.01"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.03" rgba="0.8 0.4 0.2 1"/>
            <body name="swing_tibia" pos="0 0 -0.4">
              <joint name="swing_knee" type="hinge" axis="0 -1 0" range="-2.5 0"/>
              <inertial pos="0 0 -0.128" mass="3.2" diaginertia="0.93 0.93 0.01"/>
              <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.02" rgba="0.8 0.4 0.2 1"/>
              <site name="swing_foot" pos="0 0 -0.4" size="0.02"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="stance_knee" joint="stance_knee" gear="1" ctrlrange="-100 100"/>
    <motor name="stance_hip" joint="stance_hip" gear="1" ctrlrange="-100 100"/>
    <motor name="swing_hip" joint="swing_hip" gear="1" ctrlrange="-100 100"/>
    <motor name="swing_knee" joint="swing_knee" gear="1" ctrlrange="-100 100"/>
  </actuator>
</mujoco>
