<?xml version="1.0"?>
<!-- Two one-joint fingers on a palm, for the clearance tests: finger a (pivot x = -30 mm) and
     finger b (x = +30 mm) stand along +y; a at a negative angle and b at a positive one lean
     towards each other, and their tips touch past about 0.37 rad each. Leaning far, a link's
     lower corner comes within 0.5 mm of the palm (past about 0.78 rad). -->
<robot name="toy2">
  <link name="palm">
    <collision><origin xyz="0 -0.009 0"/><geometry><box size="0.1 0.01 0.02"/></geometry></collision>
  </link>
  <joint name="a_joint" type="revolute">
    <parent link="palm"/><child link="a_link"/><origin xyz="-0.03 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="1" velocity="1"/>
  </joint>
  <link name="a_link">
    <collision><origin xyz="0 0.03 0"/><geometry><box size="0.01 0.06 0.01"/></geometry></collision>
  </link>
  <joint name="a_tip_joint" type="fixed"><parent link="a_link"/><child link="a_tip"/><origin xyz="0 0.06 0"/></joint>
  <link name="a_tip">
    <collision><geometry><sphere radius="0.008"/></geometry></collision>
  </link>
  <joint name="b_joint" type="revolute">
    <parent link="palm"/><child link="b_link"/><origin xyz="0.03 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="1" velocity="1"/>
  </joint>
  <link name="b_link">
    <collision><origin xyz="0 0.03 0"/><geometry><box size="0.01 0.06 0.01"/></geometry></collision>
  </link>
  <joint name="b_tip_joint" type="fixed"><parent link="b_link"/><child link="b_tip"/><origin xyz="0 0.06 0"/></joint>
  <link name="b_tip">
    <collision><geometry><sphere radius="0.008"/></geometry></collision>
  </link>
</robot>
