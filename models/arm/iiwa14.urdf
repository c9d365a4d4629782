<?xml version="1.0"?>
<robot name="iiwa14" xmlns:drake="http://drake.mit.edu">
  <link name="iiwa_link_0">
    <inertial><origin xyz="0 0 0.075" rpy="0 0 0"/><mass value="5"/><inertia ixx="0.021875" ixy="0" ixz="0" iyy="0.021875" iyz="0" izz="0.025"/></inertial>
    <visual name="iiwa_link_0_visual_0"><origin xyz="0 0 0.075" rpy="0 -0 -1.5708"/><geometry><capsule radius="0.1" length="0.05"/></geometry><material><color rgba="0.3 0.3 0.3 1"/></material></visual>
    <collision name="iiwa_link_0_collision_0"><origin xyz="0 0 0.075" rpy="0 -0 -1.5708"/><geometry><capsule radius="0.1" length="0.05"/></geometry></collision>
  </link>
  <link name="iiwa_link_1">
    <inertial><origin xyz="0 0 0.10125" rpy="0 0 0"/><mass value="5.76"/><inertia ixx="0.0564613" ixy="0" ixz="0" iyy="0.0564613" iyz="0" izz="0.0171601"/></inertial>
    <visual name="iiwa_link_1_visual_0"><origin xyz="0 0 0.116438" rpy="0 -0 -1.5708"/><geometry><capsule radius="0.08" length="0.131625"/></geometry><material><color rgba="0.95 0.5 0.1 1"/></material></visual>
    <collision name="iiwa_link_1_collision_0"><origin xyz="0 0 0.116438" rpy="0 -0 -1.5708"/><geometry><capsule radius="0.08" length="0.131625"/></geometry></collision>
  </link>
  <joint name="iiwa_joint_1" type="revolute">
    <parent link="iiwa_link_0"/><child link="iiwa_link_1"/><origin xyz="0 0 0.1575" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="320" velocity="1.5"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="iiwa_joint_1_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_joint_1_actuator"/></transmission>
  <link name="iiwa_link_2">
    <inertial><origin xyz="0 0.10225 0" rpy="0 0 0"/><mass value="6.35"/><inertia ixx="0.0559233" ixy="0" ixz="0" iyy="0.0145824" iyz="0" izz="0.0559233"/></inertial>
    <visual name="iiwa_link_2_visual_0"><origin xyz="0 0.117587 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.07" length="0.132925"/></geometry><material><color rgba="0.9 0.9 0.9 1"/></material></visual>
    <collision name="iiwa_link_2_collision_0"><origin xyz="0 0.117587 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.07" length="0.132925"/></geometry></collision>
  </link>
  <joint name="iiwa_joint_2" type="revolute">
    <parent link="iiwa_link_1"/><child link="iiwa_link_2"/><origin xyz="0 0 0.2025" rpy="1.5708 0 3.14159"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.094" upper="2.094" effort="320" velocity="1.5"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="iiwa_joint_2_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_2"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_joint_2_actuator"/></transmission>
  <link name="iiwa_link_3">
    <inertial><origin xyz="0 0 0.10775" rpy="0 0 0"/><mass value="3.5"/><inertia ixx="0.0327805" ixy="0" ixz="0" iyy="0.0327805" iyz="0" izz="0.00805671"/></inertial>
    <visual name="iiwa_link_3_visual_0"><origin xyz="0 0 0.123913" rpy="0 -0 -1.5708"/><geometry><capsule radius="0.07" length="0.140075"/></geometry><material><color rgba="0.95 0.5 0.1 1"/></material></visual>
    <collision name="iiwa_link_3_collision_0"><origin xyz="0 0 0.123913" rpy="0 -0 -1.5708"/><geometry><capsule radius="0.07" length="0.140075"/></geometry></collision>
  </link>
  <joint name="iiwa_joint_3" type="revolute">
    <parent link="iiwa_link_2"/><child link="iiwa_link_3"/><origin xyz="0 0.2045 0" rpy="1.5708 0 3.14159"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="176" velocity="1.5"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="iiwa_joint_3_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_3"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_joint_3_actuator"/></transmission>
  <link name="iiwa_link_4">
    <inertial><origin xyz="0 0.09225 0" rpy="0 0 0"/><mass value="3.5"/><inertia ixx="0.0257112" ixy="0" ixz="0" iyy="0.00692113" iyz="0" izz="0.0257112"/></inertial>
    <visual name="iiwa_link_4_visual_0"><origin xyz="0 0.106088 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.065" length="0.119925"/></geometry><material><color rgba="0.9 0.9 0.9 1"/></material></visual>
    <collision name="iiwa_link_4_collision_0"><origin xyz="0 0.106088 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.065" length="0.119925"/></geometry></collision>
  </link>
  <joint name="iiwa_joint_4" type="revolute">
    <parent link="iiwa_link_3"/><child link="iiwa_link_4"/><origin xyz="0 0 0.2155" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.094" upper="2.094" effort="176" velocity="1.5"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="iiwa_joint_4_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_4"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_joint_4_actuator"/></transmission>
  <link name="iiwa_link_5">
    <inertial><origin xyz="0 0 0.10775" rpy="0 0 0"/><mass value="3.5"/><inertia ixx="0.0309212" ixy="0" ixz="0" iyy="0.0309212" iyz="0" izz="0.00696962"/></inertial>
    <visual name="iiwa_link_5_visual_0"><origin xyz="0 0 0.123913" rpy="0 -0 -1.5708"/><geometry><capsule radius="0.065" length="0.140075"/></geometry><material><color rgba="0.95 0.5 0.1 1"/></material></visual>
    <collision name="iiwa_link_5_collision_0"><origin xyz="0 0 0.123913" rpy="0 -0 -1.5708"/><geometry><capsule radius="0.065" length="0.140075"/></geometry></collision>
  </link>
  <joint name="iiwa_joint_5" type="revolute">
    <parent link="iiwa_link_4"/><child link="iiwa_link_5"/><origin xyz="0 0.1845 0" rpy="1.5708 1.22465e-16 3.14159"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="110" velocity="1.5"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="iiwa_joint_5_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_5"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_joint_5_actuator"/></transmission>
  <link name="iiwa_link_6">
    <inertial><origin xyz="0 0.0405 0" rpy="0 0 0"/><mass value="1.8"/><inertia ixx="0.00569523" ixy="0" ixz="0" iyy="0.00291801" iyz="0" izz="0.00569523"/></inertial>
    <visual name="iiwa_link_6_visual_0"><origin xyz="0 0.046575 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.06" length="0.05265"/></geometry><material><color rgba="0.9 0.9 0.9 1"/></material></visual>
    <collision name="iiwa_link_6_collision_0"><origin xyz="0 0.046575 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.06" length="0.05265"/></geometry></collision>
  </link>
  <joint name="iiwa_joint_6" type="revolute">
    <parent link="iiwa_link_5"/><child link="iiwa_link_6"/><origin xyz="0 0 0.2155" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.094" upper="2.094" effort="40" velocity="1.5"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="iiwa_joint_6_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_6"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_joint_6_actuator"/></transmission>
  <link name="iiwa_link_7">
    <inertial><origin xyz="0 0 0.0225" rpy="0 0 0"/><mass value="1.2"/><inertia ixx="0.00238863" ixy="0" ixz="0" iyy="0.00238863" iyz="0" izz="0.00159004"/></inertial>
  </link>
  <joint name="iiwa_joint_7" type="revolute">
    <parent link="iiwa_link_6"/><child link="iiwa_link_7"/><origin xyz="0 0.081 0" rpy="1.5708 1.22465e-16 3.14159"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.054" upper="3.054" effort="40" velocity="1.5"/>
    <dynamics damping="0.5"/>
  </joint>
  <transmission name="iiwa_joint_7_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="iiwa_joint_7"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="iiwa_joint_7_actuator"/></transmission>
  <link name="iiwa_flange">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.01"/><inertia ixx="4e-07" ixy="0" ixz="0" iyy="4e-07" iyz="0" izz="4e-07"/></inertial>
  </link>
  <joint name="iiwa_flange_joint" type="fixed"><parent link="iiwa_link_7"/><child link="iiwa_flange"/><origin xyz="0 0 0.045" rpy="0 -0 0"/></joint>
  <drake:collision_filter_group name="arm_links">
    <drake:member link="iiwa_link_0"/>
    <drake:member link="iiwa_link_1"/>
    <drake:member link="iiwa_link_2"/>
    <drake:member link="iiwa_link_3"/>
    <drake:member link="iiwa_link_4"/>
    <drake:member link="iiwa_link_5"/>
    <drake:member link="iiwa_link_6"/>
    <drake:member link="iiwa_link_7"/>
    <drake:ignored_collision_filter_group name="arm_links"/>
  </drake:collision_filter_group>
</robot>
