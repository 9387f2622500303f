<!-- A planar walker built on gymnasium's Walker2d (walker2d.xml, v4/v5): a torso, and two legs of a thigh,
     a leg (shank) and a foot, in the x-z plane, x forward. The same links, sizes and joints as gymnasium's,
     written in local coordinates: capsules of density 1000 (torso 0.4 m long, radius 0.05; thighs 0.45 m,
     0.05; legs 0.5 m, 0.04; feet 0.2 m, 0.06, pointing forward from the ankle), joint armature 0.01 and
     damping 0.1 on the six hinges, six motors of gear 100 with ctrl in [-1, 1] (|tau| <= 100 N m), the
     root rootx / rootz / rooty (slides in x and z, a hinge about y; passive, no armature or damping).

     Two changes from gymnasium's file: the torso sits 1.21 m up instead of 1.25 m, so that q = 0 stands on
     the floor (the feet's capsules touch it) rather than 4 cm above it; and the hips bend forward up to
     60 degrees (gymnasium's thigh range, -150..0 degrees, lets a thigh only swing back of the torso's axis,
     a walk then needs the torso bent forward). The hinges turn about -y: a negative angle swings a link's
     far end back (towards -x), so a knee bends at negative angles. Mirrored bodies (thigh / thigh_left, ...)
     have the same frames, so a left/right mirror is the swap of their joints. The figure's geoms collide
     with the floor only (contype 1, conaffinity 0: the legs swing through one plane). -->
<mujoco model="walker2d">
  <compiler angle="degree" autolimits="true" inertiafromgeom="true"/>
  <option gravity="0 0 -9.81" timestep="0.002"/>
  <default>
    <joint armature="0.01" damping="0.1"/>
    <geom conaffinity="0" condim="3" contype="1" density="1000" friction="0.9 0.1 0.1" rgba="0.8 0.6 0.4 1"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="20 2 0.1" conaffinity="1" rgba="0.8 0.9 0.8 1"/>
    <body name="torso" pos="0 0 1.21">
      <joint name="rootx" type="slide" axis="1 0 0" armature="0" damping="0"/>
      <joint name="rootz" type="slide" axis="0 0 1" armature="0" damping="0"/>
      <joint name="rooty" type="hinge" axis="0 1 0" armature="0" damping="0"/>
      <geom name="torso_geom" type="capsule" fromto="0 0 0.2 0 0 -0.2" size="0.05"/>
      <body name="thigh" pos="0 0 -0.2">
        <joint name="thigh_joint" type="hinge" axis="0 -1 0" range="-150 60"/>
        <geom name="thigh_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05"/>
        <body name="leg" pos="0 0 -0.45">
          <joint name="leg_joint" type="hinge" axis="0 -1 0" range="-150 0"/>
          <geom name="leg_geom" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.04"/>
          <body name="foot" pos="0 0 -0.5">
            <joint name="foot_joint" type="hinge" axis="0 -1 0" range="-45 45"/>
            <geom name="foot_geom" type="capsule" fromto="0 0 0 0.2 0 0" size="0.06"/>
          </body>
        </body>
      </body>
      <body name="thigh_left" pos="0 0 -0.2">
        <joint name="thigh_left_joint" type="hinge" axis="0 -1 0" range="-150 60"/>
        <geom name="thigh_left_geom" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05" rgba="0.7 0.3 0.6 1"/>
        <body name="leg_left" pos="0 0 -0.45">
          <joint name="leg_left_joint" type="hinge" axis="0 -1 0" range="-150 0"/>
          <geom name="leg_left_geom" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.04" rgba="0.7 0.3 0.6 1"/>
          <body name="foot_left" pos="0 0 -0.5">
            <joint name="foot_left_joint" type="hinge" axis="0 -1 0" range="-45 45"/>
            <geom name="foot_left_geom" type="capsule" fromto="0 0 0 0.2 0 0" size="0.06" rgba="0.7 0.3 0.6 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="thigh" joint="thigh_joint" gear="100" ctrlrange="-1 1"/>
    <motor name="leg" joint="leg_joint" gear="100" ctrlrange="-1 1"/>
    <motor name="foot" joint="foot_joint" gear="100" ctrlrange="-1 1"/>
    <motor name="thigh_left" joint="thigh_left_joint" gear="100" ctrlrange="-1 1"/>
    <motor name="leg_left" joint="leg_left_joint" gear="100" ctrlrange="-1 1"/>
    <motor name="foot_left" joint="foot_left_joint" gear="100" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
