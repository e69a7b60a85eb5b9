<?xml version='1.0' encoding='utf-8'?>
<robot name="planar_5r">
  <link name="base_link">
    <visual>
      <geometry>
        <sphere radius="0.04000000000000001"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="grey"/>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.2 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="3.0"/>
      <inertia ixx="0.0009375000000000002" ixy="0.0" ixz="0.0" iyy="0.04000000000000001" iyz="0.0" izz="0.04000000000000001"/>
    </inertial>
    <visual name="link1_rod">
      <geometry>
        <cylinder radius="0.025" length="0.4"/>
      </geometry>
      <origin xyz="0.2 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="color1"/>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.0325"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="grey"/>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.175 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0007812500000000002" ixy="0.0" ixz="0.0" iyy="0.02552083333333333" iyz="0.0" izz="0.02552083333333333"/>
    </inertial>
    <visual name="link2_rod">
      <geometry>
        <cylinder radius="0.025" length="0.35"/>
      </geometry>
      <origin xyz="0.175 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="color2"/>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.0325"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="grey"/>
    </visual>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.15 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0006250000000000001" ixy="0.0" ixz="0.0" iyy="0.015" iyz="0.0" izz="0.015"/>
    </inertial>
    <visual name="link3_rod">
      <geometry>
        <cylinder radius="0.025" length="0.3"/>
      </geometry>
      <origin xyz="0.15 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="color3"/>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.0325"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="grey"/>
    </visual>
  </link>
  <link name="link4">
    <inertial>
      <origin xyz="0.125 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0004687500000000001" ixy="0.0" ixz="0.0" iyy="0.0078125" iyz="0.0" izz="0.0078125"/>
    </inertial>
    <visual name="link4_rod">
      <geometry>
        <cylinder radius="0.025" length="0.25"/>
      </geometry>
      <origin xyz="0.125 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="color4"/>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.0325"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="grey"/>
    </visual>
  </link>
  <link name="link5">
    <inertial>
      <origin xyz="0.1 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="1.0"/>
      <inertia ixx="0.00031250000000000006" ixy="0.0" ixz="0.0" iyy="0.003333333333333334" iyz="0.0" izz="0.003333333333333334"/>
    </inertial>
    <visual name="link5_rod">
      <geometry>
        <cylinder radius="0.025" length="0.2"/>
      </geometry>
      <origin xyz="0.1 0.0 0.0" rpy="-0.0 1.5707963267948966 0.0"/>
      <material name="color1"/>
    </visual>
    <visual>
      <geometry>
        <sphere radius="0.0325"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="grey"/>
    </visual>
  </link>
  <link name="tool">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0" ixy="0.0" ixz="0.0" iyy="0.0" iyz="0.0" izz="0.0"/>
    </inertial>
    <visual>
      <geometry>
        <sphere radius="0.03"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="grey"/>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="40.0" velocity="4.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.4 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="40.0" velocity="4.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.35 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="40.0" velocity="4.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.3 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="40.0" velocity="4.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0.25 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="40.0" velocity="4.0" lower="-3.141592653589793" upper="3.141592653589793"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link5"/>
    <child link="tool"/>
    <origin xyz="0.2 0.0 0.0" rpy="0.0 0.0 0.0"/>
  </joint>
  <material name="color1">
    <color rgba="0.85 0.33 0.1 1.0"/>
  </material>
  <material name="color2">
    <color rgba="0.0 0.45 0.74 1.0"/>
  </material>
  <material name="color3">
    <color rgba="0.47 0.67 0.19 1.0"/>
  </material>
  <material name="color4">
    <color rgba="0.49 0.18 0.56 1.0"/>
  </material>
  <material name="grey">
    <color rgba="0.5 0.5 0.5 1.0"/>
  </material>
</robot>
