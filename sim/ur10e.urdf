<?xml version="1.0"?>
<!-- UR10e from the published DH parameters and the ROS description frames (primitive shapes),
     with a parallel gripper of the Robotiq 2F-140 stroke (140 mm). Generated for cellbrain;
     link masses, joint limits, speeds and torques from the UR10e data sheet. -->
<robot name="ur10e">
  <material name="grey"><color rgba="0.6 0.62 0.65 1"/></material>
  <material name="blue"><color rgba="0.2 0.45 0.75 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.17 1"/></material>
  <link name="base_link"><inertial><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial></link>
  <link name="base_link_inertia">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="4.0"/><inertia ixx="0.012358" ixy="0" ixz="0" iyy="0.012358" iyz="0" izz="0.018050"/></inertial>
    <visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.095" length="0.1"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.095" length="0.1"/></geometry></collision>
  </link>
  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/><child link="base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>
  <link name="shoulder_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="7.369"/><inertia ixx="0.030259" ixy="0" ixz="0" iyy="0.030259" iyz="0" izz="0.020725"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.18"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.18"/></geometry></collision>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.1807" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="330" velocity="2.0944"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <link name="upper_arm_link">
    <inertial><origin xyz="-0.30635 0 0.176" rpy="0 0 0"/><mass value="13.051"/><inertia ixx="0.027570" ixy="0" ixz="0" iyy="0.422065" iyz="0" izz="0.422065"/></inertial>
    <visual><origin xyz="-0.30635 0 0.176" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.065" length="0.6127"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="-0.30635 0 0.176" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.065" length="0.6127"/></geometry></collision>
    <visual><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.2"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.2"/></geometry></collision>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="330" velocity="2.0944"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <link name="forearm_link">
    <inertial><origin xyz="-0.285775 0 0.04" rpy="0 0 0"/><mass value="3.989"/><inertia ixx="0.004986" ixy="0" ixz="0" iyy="0.111083" iyz="0" izz="0.111083"/></inertial>
    <visual><origin xyz="-0.285775 0 0.04" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.05" length="0.57155"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="-0.285775 0 0.04" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.05" length="0.57155"/></geometry></collision>
    <visual><origin xyz="0 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.15"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.15"/></geometry></collision>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="-0.6127 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150" velocity="3.1416"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <link name="wrist_1_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="2.1"/><inertia ixx="0.003583" ixy="0" ixz="0" iyy="0.003583" iyz="0" izz="0.002126"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.12"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.12"/></geometry></collision>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="-0.57155 0 0.17415" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="54" velocity="3.1416"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <link name="wrist_2_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="1.98"/><inertia ixx="0.003378" ixy="0" ixz="0" iyy="0.003378" iyz="0" izz="0.002005"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.12"/></geometry><material name="blue"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.12"/></geometry></collision>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 -0.11985 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="54" velocity="3.1416"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <link name="wrist_3_link">
    <inertial><origin xyz="0 0 -0.02" rpy="0 0 0"/><mass value="0.615"/><inertia ixx="0.000439" ixy="0" ixz="0" iyy="0.000439" iyz="0" izz="0.000623"/></inertial>
    <visual><origin xyz="0 0 -0.025" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.05"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 -0.025" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.05"/></geometry></collision>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0.11655 0" rpy="1.5707963267948966 3.141592653589793 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="54" velocity="3.1416"/>
    <dynamics damping="0.0" friction="0"/>
  </joint>
  <link name="flange"><inertial><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial></link>
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/><child link="flange"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>
  <link name="tool0"><inertial><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial></link>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/><child link="tool0"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>
  <link name="gripper_base">
    <inertial><origin xyz="0 0 0.045" rpy="0 0 0"/><mass value="0.8"/><inertia ixx="0.001040" ixy="0" ixz="0" iyy="0.001040" iyz="0" izz="0.001000"/></inertial>
    <visual><origin xyz="0 0 0.045" rpy="0 0 0"/><geometry><box size="0.16 0.07 0.09"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0.045" rpy="0 0 0"/><geometry><box size="0.16 0.07 0.09"/></geometry></collision>
  </link>
  <joint name="tool0-gripper" type="fixed">
    <parent link="tool0"/><child link="gripper_base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="finger_left">
    <inertial><origin xyz="0 0.01 0.15" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="0.000122" ixy="0" ixz="0" iyy="0.000122" iyz="0" izz="0.000005"/></inertial>
    <visual><origin xyz="0 0.01 0.15" rpy="0 0 0"/><geometry><box size="0.03 0.02 0.12"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0.01 0.15" rpy="0 0 0"/><geometry><box size="0.03 0.02 0.12"/></geometry></collision>
  </link>
  <joint name="finger_left_joint" type="prismatic">
    <parent link="gripper_base"/><child link="finger_left"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.07" effort="125" velocity="0.25"/>
    <dynamics damping="1.0" friction="0"/>
  </joint>
  <link name="finger_right">
    <inertial><origin xyz="0 -0.01 0.15" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="0.000122" ixy="0" ixz="0" iyy="0.000122" iyz="0" izz="0.000005"/></inertial>
    <visual><origin xyz="0 -0.01 0.15" rpy="0 0 0"/><geometry><box size="0.03 0.02 0.12"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 -0.01 0.15" rpy="0 0 0"/><geometry><box size="0.03 0.02 0.12"/></geometry></collision>
  </link>
  <joint name="finger_right_joint" type="prismatic">
    <parent link="gripper_base"/><child link="finger_right"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.07" effort="125" velocity="0.25"/>
    <dynamics damping="1.0" friction="0"/>
  </joint>
  <link name="tcp"><inertial><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial></link>
  <joint name="gripper-tcp" type="fixed">
    <parent link="gripper_base"/><child link="tcp"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
  </joint>
</robot>
