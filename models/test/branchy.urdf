<?xml version="1.0"?>
<!-- A small test tree: prismatic, continuous and unaligned-axis revolute joints, fixed links
     (merged into their parents), and siblings whose document order differs from their
     joint-name order (checks the depth-first, name-sorted joint ordering). -->
<robot name="branchy">
  <link name="base">
    <inertial><origin xyz="0.01 0.02 0.05" rpy="0.1 0 0.2"/><mass value="3.0"/>
      <inertia ixx="0.03" ixy="0.001" ixz="0.0" iyy="0.025" iyz="0.002" izz="0.02"/></inertial>
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.2 0.2 0.1"/></geometry></collision>
  </link>
  <link name="slider">
    <inertial><origin xyz="0 0 0.1"/><mass value="1.0"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="z_slide" type="prismatic">
    <parent link="base"/><child link="slider"/>
    <origin xyz="0.1 0 0.1" rpy="0 0 0.3"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-0.2" upper="0.3" effort="100" velocity="1"/>
  </joint>
  <link name="wheel">
    <inertial><origin xyz="0 0 0"/><mass value="0.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.003"/></inertial>
  </link>
  <joint name="b_wheel" type="continuous">
    <parent link="slider"/><child link="wheel"/>
    <origin xyz="0 0.05 0.2" rpy="0.2 -0.1 0"/><axis xyz="1 0 0"/>
    <limit effort="10" velocity="20"/>
  </joint>
  <link name="arm1">
    <inertial><origin xyz="0 0 0.15" rpy="0 0.3 0"/><mass value="1.2"/>
      <inertia ixx="0.01" ixy="0.0005" ixz="0.0002" iyy="0.011" iyz="0.0001" izz="0.002"/></inertial>
  </link>
  <joint name="a_shoulder" type="revolute">
    <parent link="base"/><child link="arm1"/>
    <origin xyz="0 0.1 0.1" rpy="0 0 0"/><axis xyz="0.3 -0.5 0.8"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/>
  </joint>
  <link name="arm1_cover">
    <inertial><origin xyz="0.02 0 0.05"/><mass value="0.3"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0003"/></inertial>
  </link>
  <joint name="arm1_cover_fixed" type="fixed">
    <parent link="arm1"/><child link="arm1_cover"/>
    <origin xyz="0 0 0.1" rpy="0.5 0 0"/>
  </joint>
  <link name="arm2">
    <inertial><origin xyz="0 0 0.1"/><mass value="0.8"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="arm1_cover"/><child link="arm2"/>
    <origin xyz="0 0 0.2" rpy="0 0.4 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0.5" effort="30" velocity="3"/>
  </joint>
  <link name="tool"/>
  <joint name="tool_fixed" type="fixed">
    <parent link="arm2"/><child link="tool"/>
    <origin xyz="0 0.02 0.25" rpy="0 0 1.0"/>
  </joint>
</robot>
