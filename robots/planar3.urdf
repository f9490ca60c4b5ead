<?xml version="1.0"?>
<!-- Planar 3-finger hand for reach-icr, in the z = 0 plane (all joint axes along z).
     Unitless scale matched to the built-in 2D objects (ellipse semi-axes 2 x 1, circle
     radius 1, polar radius ~2.3-4.3): palm 3.0 wide along x, fingers at x = -1.2, 0, 1.2
     pointing +y at q = 0, links 1.2 / 1.0 / 0.8 long and 0.16 thick, fingertip spheres of
     radius 0.15 centred at the frames <finger>_tip. The palm box spans y in [-0.4, -0.1], clear
     of the proximal links at any angle; finger joints sit on y = 0. Written for this project. -->
<robot name="planar3">
  <link name="palm">
    <inertial><mass value="1.0"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <visual><origin xyz="0 -0.25 0"/><geometry><box size="3.0 0.3 0.2"/></geometry></visual>
    <collision><origin xyz="0 -0.25 0"/><geometry><box size="3.0 0.3 0.2"/></geometry></collision>
  </link>
  <link name="left_link1">
    <inertial><origin xyz="0 0.6 0"/><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0.6 0"/><geometry><box size="0.16 1.2 0.16"/></geometry></visual>
    <collision><origin xyz="0 0.6 0"/><geometry><box size="0.16 1.2 0.16"/></geometry></collision>
  </link>
  <joint name="left_joint1" type="revolute">
    <parent link="palm"/><child link="left_link1"/>
    <origin xyz="-1.2 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="10" velocity="2"/>
  </joint>
  <link name="left_link2">
    <inertial><origin xyz="0 0.5 0"/><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0.5 0"/><geometry><box size="0.16 1 0.16"/></geometry></visual>
    <collision><origin xyz="0 0.5 0"/><geometry><box size="0.16 1 0.16"/></geometry></collision>
  </link>
  <joint name="left_joint2" type="revolute">
    <parent link="left_link1"/><child link="left_link2"/>
    <origin xyz="0 1.2 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.75" upper="1.75" effort="10" velocity="2"/>
  </joint>
  <link name="left_link3">
    <inertial><origin xyz="0 0.4 0"/><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0.4 0"/><geometry><box size="0.16 0.8 0.16"/></geometry></visual>
    <collision><origin xyz="0 0.4 0"/><geometry><box size="0.16 0.8 0.16"/></geometry></collision>
  </link>
  <joint name="left_joint3" type="revolute">
    <parent link="left_link2"/><child link="left_link3"/>
    <origin xyz="0 1 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.75" upper="1.75" effort="10" velocity="2"/>
  </joint>
  <link name="left_tip">
    <inertial><mass value="0.05"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><geometry><sphere radius="0.15"/></geometry></visual>
    <collision><geometry><sphere radius="0.15"/></geometry></collision>
  </link>
  <joint name="left_tip_joint" type="fixed">
    <parent link="left_link3"/><child link="left_tip"/><origin xyz="0 0.8 0" rpy="0 0 0"/>
  </joint>
  <link name="middle_link1">
    <inertial><origin xyz="0 0.6 0"/><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0.6 0"/><geometry><box size="0.16 1.2 0.16"/></geometry></visual>
    <collision><origin xyz="0 0.6 0"/><geometry><box size="0.16 1.2 0.16"/></geometry></collision>
  </link>
  <joint name="middle_joint1" type="revolute">
    <parent link="palm"/><child link="middle_link1"/>
    <origin xyz="0.0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="10" velocity="2"/>
  </joint>
  <link name="middle_link2">
    <inertial><origin xyz="0 0.5 0"/><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0.5 0"/><geometry><box size="0.16 1 0.16"/></geometry></visual>
    <collision><origin xyz="0 0.5 0"/><geometry><box size="0.16 1 0.16"/></geometry></collision>
  </link>
  <joint name="middle_joint2" type="revolute">
    <parent link="middle_link1"/><child link="middle_link2"/>
    <origin xyz="0 1.2 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.75" upper="1.75" effort="10" velocity="2"/>
  </joint>
  <link name="middle_link3">
    <inertial><origin xyz="0 0.4 0"/><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0.4 0"/><geometry><box size="0.16 0.8 0.16"/></geometry></visual>
    <collision><origin xyz="0 0.4 0"/><geometry><box size="0.16 0.8 0.16"/></geometry></collision>
  </link>
  <joint name="middle_joint3" type="revolute">
    <parent link="middle_link2"/><child link="middle_link3"/>
    <origin xyz="0 1 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.75" upper="1.75" effort="10" velocity="2"/>
  </joint>
  <link name="middle_tip">
    <inertial><mass value="0.05"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><geometry><sphere radius="0.15"/></geometry></visual>
    <collision><geometry><sphere radius="0.15"/></geometry></collision>
  </link>
  <joint name="middle_tip_joint" type="fixed">
    <parent link="middle_link3"/><child link="middle_tip"/><origin xyz="0 0.8 0" rpy="0 0 0"/>
  </joint>
  <link name="right_link1">
    <inertial><origin xyz="0 0.6 0"/><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0.6 0"/><geometry><box size="0.16 1.2 0.16"/></geometry></visual>
    <collision><origin xyz="0 0.6 0"/><geometry><box size="0.16 1.2 0.16"/></geometry></collision>
  </link>
  <joint name="right_joint1" type="revolute">
    <parent link="palm"/><child link="right_link1"/>
    <origin xyz="1.2 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="10" velocity="2"/>
  </joint>
  <link name="right_link2">
    <inertial><origin xyz="0 0.5 0"/><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0.5 0"/><geometry><box size="0.16 1 0.16"/></geometry></visual>
    <collision><origin xyz="0 0.5 0"/><geometry><box size="0.16 1 0.16"/></geometry></collision>
  </link>
  <joint name="right_joint2" type="revolute">
    <parent link="right_link1"/><child link="right_link2"/>
    <origin xyz="0 1.2 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.75" upper="1.75" effort="10" velocity="2"/>
  </joint>
  <link name="right_link3">
    <inertial><origin xyz="0 0.4 0"/><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0.4 0"/><geometry><box size="0.16 0.8 0.16"/></geometry></visual>
    <collision><origin xyz="0 0.4 0"/><geometry><box size="0.16 0.8 0.16"/></geometry></collision>
  </link>
  <joint name="right_joint3" type="revolute">
    <parent link="right_link2"/><child link="right_link3"/>
    <origin xyz="0 1 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.75" upper="1.75" effort="10" velocity="2"/>
  </joint>
  <link name="right_tip">
    <inertial><mass value="0.05"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><geometry><sphere radius="0.15"/></geometry></visual>
    <collision><geometry><sphere radius="0.15"/></geometry></collision>
  </link>
  <joint name="right_tip_joint" type="fixed">
    <parent link="right_link3"/><child link="right_tip"/><origin xyz="0 0.8 0" rpy="0 0 0"/>
  </joint>
</robot>
