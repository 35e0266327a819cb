<?xml version='1.0' encoding='utf-8'?>
<robot name="hydroarm_paper">
  <link name="base_link">
    <visual name="pedestal">
      <geometry>
        <box size="0.3 0.3 0.04"/>
      </geometry>
      <origin xyz="0.0 0.0 0.02" rpy="0.0 0.0 0.0"/>
      <material name="base">
        <color rgba="0.25 0.25 0.28 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0.0 0.0 0.15" rpy="0.0 0.0 0.0"/>
      <mass value="5.0"/>
      <inertia ixx="0.005000000000000001" ixy="0.0" ixz="0.0" iyy="0.005000000000000001" iyz="0.0" izz="0.005000000000000001"/>
    </inertial>
    <visual name="column">
      <geometry>
        <cylinder radius="0.05" length="0.3"/>
      </geometry>
      <origin xyz="0.0 0.0 0.15" rpy="0.0 0.0 0.0"/>
      <material name="link1">
        <color rgba="0.12 0.35 0.75 1.0"/>
      </material>
    </visual>
    <visual name="shoulder_actuator">
      <geometry>
        <cylinder radius="0.07" length="0.16"/>
      </geometry>
      <origin xyz="0.0 0.0 0.3" rpy="1.5707963267948966 0.0 0.0"/>
      <material name="actuator">
        <color rgba="0.55 0.55 0.6 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.0 0.0 0.5" rpy="0.0 0.0 0.0"/>
      <mass value="5.0"/>
      <inertia ixx="0.005000000000000001" ixy="0.0" ixz="0.0" iyy="0.005000000000000001" iyz="0.0" izz="0.005000000000000001"/>
    </inertial>
    <visual name="upper_arm">
      <geometry>
        <box size="0.06 0.06 0.5"/>
      </geometry>
      <origin xyz="0.0 0.0 0.25" rpy="0.0 0.0 0.0"/>
      <material name="link2">
        <color rgba="0.95 0.55 0.1 1.0"/>
      </material>
    </visual>
    <visual name="elbow">
      <geometry>
        <cylinder radius="0.045" length="0.09"/>
      </geometry>
      <origin xyz="0.0 0.0 0.5" rpy="1.5707963267948966 0.0 0.0"/>
      <material name="actuator">
        <color rgba="0.55 0.55 0.6 1.0"/>
      </material>
    </visual>
    <visual name="cylinder_barrel">
      <geometry>
        <cylinder radius="0.028" length="0.25"/>
      </geometry>
      <origin xyz="-0.07 0.0 0.22" rpy="0.0 0.0 0.0"/>
      <material name="actuator">
        <color rgba="0.55 0.55 0.6 1.0"/>
      </material>
    </visual>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.0 0.0 0.2" rpy="0.0 0.0 0.0"/>
      <mass value="5.0"/>
      <inertia ixx="0.005000000000000001" ixy="0.0" ixz="0.0" iyy="0.005000000000000001" iyz="0.0" izz="0.005000000000000001"/>
    </inertial>
    <visual name="forearm">
      <geometry>
        <box size="0.05 0.05 0.2"/>
      </geometry>
      <origin xyz="0.0 0.0 0.1" rpy="0.0 0.0 0.0"/>
      <material name="link3">
        <color rgba="0.2 0.7 0.3 1.0"/>
      </material>
    </visual>
  </link>
  <link name="ee_link">
    <visual name="tool">
      <geometry>
        <sphere radius="0.03"/>
      </geometry>
      <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
      <material name="ee">
        <color rgba="0.85 0.15 0.15 1.0"/>
      </material>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 0.0 1.0"/>
    <limit effort="1127.0" velocity="2.5" lower="-2.0943951023931953" upper="2.0943951023931953"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0 0.0 0.3" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="1127.0" velocity="2.5" lower="-0.5235987755982988" upper="2.0943951023931953"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.0 0.0 0.5" rpy="0.0 0.0 0.0"/>
    <axis xyz="0.0 1.0 0.0"/>
    <limit effort="1150.0" velocity="3.0" lower="0.17453292519943295" upper="2.792526803190927"/>
  </joint>
  <joint name="ee_joint" type="fixed">
    <parent link="link3"/>
    <child link="ee_link"/>
    <origin xyz="0.0 0.0 0.2" rpy="0.0 0.0 0.0"/>
  </joint>
  <material name="base">
    <color rgba="0.25 0.25 0.28 1.0"/>
  </material>
  <material name="link1">
    <color rgba="0.12 0.35 0.75 1.0"/>
  </material>
  <material name="link2">
    <color rgba="0.95 0.55 0.1 1.0"/>
  </material>
  <material name="link3">
    <color rgba="0.2 0.7 0.3 1.0"/>
  </material>
  <material name="actuator">
    <color rgba="0.55 0.55 0.6 1.0"/>
  </material>
  <material name="ee">
    <color rgba="0.85 0.15 0.15 1.0"/>
  </material>
</robot>
