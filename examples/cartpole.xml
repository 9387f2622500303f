<!-- Kelly (2017), "An Introduction to Trajectory Optimization", cart-pole swing-up:
     cart 1 kg on a rail (|x| <= 2 m), pole a point mass of 0.3 kg at 0.5 m on a massless rod,
     pushed by a horizontal force |u| <= 20 N. q = (x, theta) as Kelly defines them: the pole's mass at
     (x + l sin theta, -l cos theta), theta = 0 hangs down, pi is upright. The hinge axis is -y because a
     positive rotation about +y would put the mass at x - l sin theta (the mirrored problem). -->
<mujoco model="cartpole">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81" timestep="0.001"/>
  <worldbody>
    <body name="cart">
      <joint name="slider" type="slide" axis="1 0 0" range="-2 2"/>
      <inertial pos="0 0 0" mass="1" diaginertia="1e-3 1e-3 1e-3"/>
      <geom type="box" size="0.1 0.05 0.05" contype="0" conaffinity="0"/>
      <body name="pole">
        <joint name="hinge" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 -0.5" mass="0.3" diaginertia="1e-9 1e-9 1e-9"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.01" mass="0" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="slider" gear="1" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
