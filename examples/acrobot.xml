<!-- Drake's acrobot (examples/acrobot/Acrobot.urdf parameters): m1 = m2 = 1 kg, l1 = 1 m, l2 = 2 m,
     lc1 = 0.5 m, lc2 = 1 m, I1 = 0.083, I2 = 0.33 kg m^2 about the COM, joint damping 0.1,
     torque at the elbow only, |u| <= 8 N m. theta1 = theta2 = 0 hangs down. -->
<mujoco model="acrobot">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81" timestep="0.001"/>
  <worldbody>
    <body name="upper_link">
      <joint name="shoulder" type="hinge" axis="0 1 0" damping="0.1"/>
      <inertial pos="0 0 -0.5" mass="1" diaginertia="0.083 0.083 0.083"/>
      <geom type="capsule" fromto="0 0 0 0 0 -1" size="0.03" mass="0" contype="0" conaffinity="0"/>
      <body name="lower_link" pos="0 0 -1">
        <joint name="elbow" type="hinge" axis="0 1 0" damping="0.1"/>
        <inertial pos="0 0 -1" mass="1" diaginertia="0.33 0.33 0.33"/>
        <geom type="capsule" fromto="0 0 0 0 0 -2" size="0.03" mass="0" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="elbow" joint="elbow" gear="1" ctrlrange="-8 8"/>
  </actuator>
</mujoco>
