<?xml version="1.0"?>
<!-- The 7-DOF arm of arm_7dof.xml as a URDF (what a ROS robot publishes on robot_description):
     the same links, joint origins, axes, limits and inertias; the hand is the link "hand" on a fixed
     joint 0.1 m beyond the wrist (MuJoCo keeps it as a body: fusestatic is off). -->
<robot name="arm_7dof">
  <mujoco><compiler fusestatic="false" discardvisual="false"/></mujoco>
  <link name="base_link">
    <inertial><origin xyz="0 0 0.05"/><mass value="5.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.016"/></inertial>
  </link>
  <link name="link_1">
    <inertial><origin xyz="0 0 0.12"/><mass value="3.0"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.005"/></inertial>
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="120" velocity="2.5"/>
    <dynamics damping="0.5" friction="0.05"/>
  </joint>
  <link name="link_2">
    <inertial><origin xyz="0 0 0.15"/><mass value="2.5"/><inertia ixx="0.025" ixy="0" ixz="0" iyy="0.025" iyz="0" izz="0.004"/></inertial>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0 0 0.23" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="1.8" effort="150" velocity="2.5"/>
    <dynamics damping="0.5" friction="0.05"/>
  </joint>
  <link name="link_3">
    <inertial><origin xyz="0.03 0 0.03"/><mass value="1.5"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.002"/></inertial>
  </link>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="80" velocity="2.5"/>
    <dynamics damping="0.5" friction="0.05"/>
  </joint>
  <link name="link_4">
    <inertial><origin xyz="-0.03 0 0.15"/><mass value="1.5"/><inertia ixx="0.015" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.002"/></inertial>
  </link>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0.06 0 0.05" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-0.1" upper="3.0" effort="100" velocity="2.5"/>
    <dynamics damping="0.5" friction="0.05"/>
  </joint>
  <link name="link_5">
    <inertial><origin xyz="0 0 0.025"/><mass value="0.8"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="-0.06 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="20" velocity="2.5"/>
    <dynamics damping="0.5" friction="0.05"/>
  </joint>
  <link name="link_6">
    <inertial><origin xyz="0.04 0 0.01"/><mass value="0.6"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0008"/></inertial>
  </link>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="2.0" effort="20" velocity="2.5"/>
    <dynamics damping="0.5" friction="0.05"/>
  </joint>
  <link name="link_7">
    <inertial><origin xyz="0 0 0.05"/><mass value="0.4"/><inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0002"/></inertial>
  </link>
  <joint name="joint_7" type="revolute">
    <parent link="link_6"/><child link="link_7"/>
    <origin xyz="0.08 0 0.02" rpy="0 1.5707963267948966 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="10" velocity="2.5"/>
    <dynamics damping="0.5" friction="0.05"/>
  </joint>
  <link name="hand">
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
  </link>
  <joint name="hand_mount" type="fixed">
    <parent link="link_7"/><child link="hand"/><origin xyz="0 0 0.1" rpy="0 0 0"/>
  </joint>
</robot>
