<mujoco model="three_finger">
  <!-- A 3-finger hand written for reach-icr's examples (BSD-3-Clause, like the project): fingers
       120 degrees apart on a 45 mm circle, pointing +z; each has a spread hinge (about the radial
       axis) and curls towards the axis with a base and a distal hinge (60 + 45 mm capsules of
       radius 6 mm); fingertip spheres of radius 12 mm with a site at their centre. The palm is a
       50 mm disc below the fingers. -->
  <compiler angle="radian"/>
  <worldbody>
    <body name="palm" pos="0 0 0">
      <geom name="palm_plate" type="cylinder" size="0.05 0.008" rgba="0.2 0.2 0.22 1"/>
      <body name="f0_proximal" pos="0.045000 0.000000 0.012">
        <joint name="f0_spread" type="hinge" axis="1.000000 0.000000 0" range="-0.5 0.5"/>
        <joint name="f0_base" type="hinge" axis="-0.000000 1.000000 0" range="-0.9 1.2"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.06" size="0.006" rgba="0.35 0.38 0.42 1"/>
        <body name="f0_distal" pos="0 0 0.06">
          <joint name="f0_tip" type="hinge" axis="-0.000000 1.000000 0" range="-0.3 1.5"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.045" size="0.006" rgba="0.35 0.38 0.42 1"/>
          <geom type="sphere" pos="0 0 0.045" size="0.012" rgba="0.8 0.8 0.8 1"/>
          <site name="f0_tip_site" pos="0 0 0.045"/>
        </body>
      </body>
      <body name="f1_proximal" pos="-0.022500 0.038971 0.012">
        <joint name="f1_spread" type="hinge" axis="-0.500000 0.866025 0" range="-0.5 0.5"/>
        <joint name="f1_base" type="hinge" axis="-0.866025 -0.500000 0" range="-0.9 1.2"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.06" size="0.006" rgba="0.35 0.38 0.42 1"/>
        <body name="f1_distal" pos="0 0 0.06">
          <joint name="f1_tip" type="hinge" axis="-0.866025 -0.500000 0" range="-0.3 1.5"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.045" size="0.006" rgba="0.35 0.38 0.42 1"/>
          <geom type="sphere" pos="0 0 0.045" size="0.012" rgba="0.8 0.8 0.8 1"/>
          <site name="f1_tip_site" pos="0 0 0.045"/>
        </body>
      </body>
      <body name="f2_proximal" pos="-0.022500 -0.038971 0.012">
        <joint name="f2_spread" type="hinge" axis="-0.500000 -0.866025 0" range="-0.5 0.5"/>
        <joint name="f2_base" type="hinge" axis="0.866025 -0.500000 0" range="-0.9 1.2"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.06" size="0.006" rgba="0.35 0.38 0.42 1"/>
        <body name="f2_distal" pos="0 0 0.06">
          <joint name="f2_tip" type="hinge" axis="0.866025 -0.500000 0" range="-0.3 1.5"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.045" size="0.006" rgba="0.35 0.38 0.42 1"/>
          <geom type="sphere" pos="0 0 0.045" size="0.012" rgba="0.8 0.8 0.8 1"/>
          <site name="f2_tip_site" pos="0 0 0.045"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
