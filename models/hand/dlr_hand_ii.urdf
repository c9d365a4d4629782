<?xml version="1.0"?>
<robot name="dlr_hand_ii" xmlns:drake="http://drake.mit.edu">
  <link name="hand_base">
    <inertial><origin xyz="0 -0.012 0.05" rpy="0 0 0"/><mass value="1"/><inertia ixx="0.00224167" ixy="0" ixz="0" iyy="0.00184167" iyz="0" izz="0.00241667"/></inertial>
    <visual name="hand_base_visual_0"><origin xyz="0 -0.012 0.05" rpy="0 -0 0"/><geometry><box size="0.11 0.13 0.1"/></geometry><material><color rgba="0.25 0.25 0.28 1"/></material></visual>
    <collision name="hand_base_collision_0"><origin xyz="0 -0.012 0.05" rpy="0 -0 0"/><geometry><box size="0.11 0.13 0.1"/></geometry></collision>
  </link>
  <link name="f1_base">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="5.76e-06" ixy="0" ixz="0" iyy="5.76e-06" iyz="0" izz="5.76e-06"/></inertial>
    <visual name="f1_base_visual_0"><origin xyz="0 0 0" rpy="0 -0 0"/><geometry><sphere radius="0.012"/></geometry><material><color rgba="0.5 0.5 0.55 1"/></material></visual>
    <collision name="f1_base_collision_0"><origin xyz="0 0 0" rpy="0 -0 0"/><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
  <joint name="f1_proximal" type="revolute">
    <parent link="hand_base"/><child link="f1_base"/><origin xyz="-0.005785 -0.061149 0.132621" rpy="0.144645 -1.48546 -2.44654"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="10"/>
    <dynamics damping="0"/>
  </joint>
  <transmission name="f1_proximal_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="f1_proximal"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="f1_proximal_actuator"/></transmission>
  <link name="f1_knuckle">
    <inertial><origin xyz="0.0375 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="5.8091e-06" ixy="0" ixz="0" iyy="4.8791e-05" iyz="0" izz="4.8791e-05"/></inertial>
    <visual name="f1_knuckle_visual_0"><origin xyz="0.0375 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.011" length="0.059"/></geometry><material><color rgba="0.75 0.75 0.78 1"/></material></visual>
    <collision name="f1_knuckle_collision_0"><origin xyz="0.0375 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.011" length="0.059"/></geometry></collision>
  </link>
  <joint name="f1_knuckle" type="revolute">
    <parent link="f1_base"/><child link="f1_knuckle"/><origin xyz="0 0 0" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.34" upper="1.5" effort="1" velocity="10"/>
    <dynamics damping="0"/>
  </joint>
  <transmission name="f1_knuckle_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="f1_knuckle"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="f1_knuckle_actuator"/></transmission>
  <link name="f1_middle">
    <inertial><origin xyz="0.02 0 0" rpy="0 0 0"/><mass value="0.075"/><inertia ixx="3.50806e-06" ixy="0" ixz="0" iyy="1.28395e-05" iyz="0" izz="1.28395e-05"/></inertial>
    <visual name="f1_middle_visual_0"><origin xyz="0.02 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.01" length="0.028"/></geometry><material><color rgba="0.75 0.75 0.78 1"/></material></visual>
    <collision name="f1_middle_collision_0"><origin xyz="0.02 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.01" length="0.028"/></geometry></collision>
  </link>
  <joint name="f1_middle" type="revolute">
    <parent link="f1_knuckle"/><child link="f1_middle"/><origin xyz="0.075 0 0" rpy="0 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.13" upper="1.7" effort="1" velocity="10"/>
    <dynamics damping="0"/>
  </joint>
  <transmission name="f1_middle_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="f1_middle"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="f1_middle_actuator"/></transmission>
  <link name="f1_distal">
    <inertial><origin xyz="0 0.0175 0" rpy="0 0 0"/><mass value="0.025"/><inertia ixx="3.60445e-06" ixy="0" ixz="0" iyy="1.05225e-06" iyz="0" izz="3.60445e-06"/></inertial>
    <visual name="f1_distal_visual_0"><origin xyz="0 0.0175 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.0095" length="0.025"/></geometry><material><color rgba="0.85 0.55 0.2 1"/></material></visual>
    <collision name="f1_distal_collision_0"><origin xyz="0 0.0175 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.0095" length="0.025"/></geometry></collision>
  </link>
  <joint name="f1_distal" type="revolute">
    <parent link="f1_middle"/><child link="f1_distal"/><origin xyz="0.04 0 0" rpy="0 0 -1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.13" upper="1.7" velocity="10"/>
    <dynamics damping="0"/>
    <mimic joint="f1_middle" multiplier="1" offset="0"/>
  </joint>
  <link name="f2_base">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="5.76e-06" ixy="0" ixz="0" iyy="5.76e-06" iyz="0" izz="5.76e-06"/></inertial>
    <visual name="f2_base_visual_0"><origin xyz="0 0 0" rpy="0 -0 0"/><geometry><sphere radius="0.012"/></geometry><material><color rgba="0.5 0.5 0.55 1"/></material></visual>
    <collision name="f2_base_collision_0"><origin xyz="0 0 0" rpy="0 -0 0"/><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
  <joint name="f2_proximal" type="revolute">
    <parent link="hand_base"/><child link="f2_base"/><origin xyz="-0.048151 -0.012102 0.1333" rpy="-0.384641 -1.33729 -2.70852"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="10"/>
    <dynamics damping="0"/>
  </joint>
  <transmission name="f2_proximal_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="f2_proximal"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="f2_proximal_actuator"/></transmission>
  <link name="f2_knuckle">
    <inertial><origin xyz="0.0375 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="5.8091e-06" ixy="0" ixz="0" iyy="4.8791e-05" iyz="0" izz="4.8791e-05"/></inertial>
    <visual name="f2_knuckle_visual_0"><origin xyz="0.0375 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.011" length="0.059"/></geometry><material><color rgba="0.75 0.75 0.78 1"/></material></visual>
    <collision name="f2_knuckle_collision_0"><origin xyz="0.0375 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.011" length="0.059"/></geometry></collision>
  </link>
  <joint name="f2_knuckle" type="revolute">
    <parent link="f2_base"/><child link="f2_knuckle"/><origin xyz="0 0 0" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.34" upper="1.5" effort="1" velocity="10"/>
    <dynamics damping="0"/>
  </joint>
  <transmission name="f2_knuckle_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="f2_knuckle"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="f2_knuckle_actuator"/></transmission>
  <link name="f2_middle">
    <inertial><origin xyz="0.02 0 0" rpy="0 0 0"/><mass value="0.075"/><inertia ixx="3.50806e-06" ixy="0" ixz="0" iyy="1.28395e-05" iyz="0" izz="1.28395e-05"/></inertial>
    <visual name="f2_middle_visual_0"><origin xyz="0.02 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.01" length="0.028"/></geometry><material><color rgba="0.75 0.75 0.78 1"/></material></visual>
    <collision name="f2_middle_collision_0"><origin xyz="0.02 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.01" length="0.028"/></geometry></collision>
  </link>
  <joint name="f2_middle" type="revolute">
    <parent link="f2_knuckle"/><child link="f2_middle"/><origin xyz="0.075 0 0" rpy="0 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.13" upper="1.7" effort="1" velocity="10"/>
    <dynamics damping="0"/>
  </joint>
  <transmission name="f2_middle_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="f2_middle"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="f2_middle_actuator"/></transmission>
  <link name="f2_distal">
    <inertial><origin xyz="0 0.0175 0" rpy="0 0 0"/><mass value="0.025"/><inertia ixx="3.60445e-06" ixy="0" ixz="0" iyy="1.05225e-06" iyz="0" izz="3.60445e-06"/></inertial>
    <visual name="f2_distal_visual_0"><origin xyz="0 0.0175 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.0095" length="0.025"/></geometry><material><color rgba="0.85 0.55 0.2 1"/></material></visual>
    <collision name="f2_distal_collision_0"><origin xyz="0 0.0175 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.0095" length="0.025"/></geometry></collision>
  </link>
  <joint name="f2_distal" type="revolute">
    <parent link="f2_middle"/><child link="f2_distal"/><origin xyz="0.04 0 0" rpy="0 0 -1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.13" upper="1.7" velocity="10"/>
    <dynamics damping="0"/>
    <mimic joint="f2_middle" multiplier="1" offset="0"/>
  </joint>
  <link name="f3_base">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="5.76e-06" ixy="0" ixz="0" iyy="5.76e-06" iyz="0" izz="5.76e-06"/></inertial>
    <visual name="f3_base_visual_0"><origin xyz="0 0 0" rpy="0 -0 0"/><geometry><sphere radius="0.012"/></geometry><material><color rgba="0.5 0.5 0.55 1"/></material></visual>
    <collision name="f3_base_collision_0"><origin xyz="0 0 0" rpy="0 -0 0"/><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
  <joint name="f3_proximal" type="revolute">
    <parent link="hand_base"/><child link="f3_base"/><origin xyz="-0.045982 0.027692 0.138844" rpy="-0.384641 -1.33729 -2.70852"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="10"/>
    <dynamics damping="0"/>
  </joint>
  <transmission name="f3_proximal_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="f3_proximal"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="f3_proximal_actuator"/></transmission>
  <link name="f3_knuckle">
    <inertial><origin xyz="0.0375 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="5.8091e-06" ixy="0" ixz="0" iyy="4.8791e-05" iyz="0" izz="4.8791e-05"/></inertial>
    <visual name="f3_knuckle_visual_0"><origin xyz="0.0375 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.011" length="0.059"/></geometry><material><color rgba="0.75 0.75 0.78 1"/></material></visual>
    <collision name="f3_knuckle_collision_0"><origin xyz="0.0375 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.011" length="0.059"/></geometry></collision>
  </link>
  <joint name="f3_knuckle" type="revolute">
    <parent link="f3_base"/><child link="f3_knuckle"/><origin xyz="0 0 0" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.34" upper="1.5" effort="1" velocity="10"/>
    <dynamics damping="0"/>
  </joint>
  <transmission name="f3_knuckle_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="f3_knuckle"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="f3_knuckle_actuator"/></transmission>
  <link name="f3_middle">
    <inertial><origin xyz="0.02 0 0" rpy="0 0 0"/><mass value="0.075"/><inertia ixx="3.50806e-06" ixy="0" ixz="0" iyy="1.28395e-05" iyz="0" izz="1.28395e-05"/></inertial>
    <visual name="f3_middle_visual_0"><origin xyz="0.02 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.01" length="0.028"/></geometry><material><color rgba="0.75 0.75 0.78 1"/></material></visual>
    <collision name="f3_middle_collision_0"><origin xyz="0.02 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.01" length="0.028"/></geometry></collision>
  </link>
  <joint name="f3_middle" type="revolute">
    <parent link="f3_knuckle"/><child link="f3_middle"/><origin xyz="0.075 0 0" rpy="0 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.13" upper="1.7" effort="1" velocity="10"/>
    <dynamics damping="0"/>
  </joint>
  <transmission name="f3_middle_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="f3_middle"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="f3_middle_actuator"/></transmission>
  <link name="f3_distal">
    <inertial><origin xyz="0 0.0175 0" rpy="0 0 0"/><mass value="0.025"/><inertia ixx="3.60445e-06" ixy="0" ixz="0" iyy="1.05225e-06" iyz="0" izz="3.60445e-06"/></inertial>
    <visual name="f3_distal_visual_0"><origin xyz="0 0.0175 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.0095" length="0.025"/></geometry><material><color rgba="0.85 0.55 0.2 1"/></material></visual>
    <collision name="f3_distal_collision_0"><origin xyz="0 0.0175 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.0095" length="0.025"/></geometry></collision>
  </link>
  <joint name="f3_distal" type="revolute">
    <parent link="f3_middle"/><child link="f3_distal"/><origin xyz="0.04 0 0" rpy="0 0 -1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.13" upper="1.7" velocity="10"/>
    <dynamics damping="0"/>
    <mimic joint="f3_middle" multiplier="1" offset="0"/>
  </joint>
  <link name="f4_base">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="5.76e-06" ixy="0" ixz="0" iyy="5.76e-06" iyz="0" izz="5.76e-06"/></inertial>
    <visual name="f4_base_visual_0"><origin xyz="0 0 0" rpy="0 -0 0"/><geometry><sphere radius="0.012"/></geometry><material><color rgba="0.5 0.5 0.55 1"/></material></visual>
    <collision name="f4_base_collision_0"><origin xyz="0 0 0" rpy="0 -0 0"/><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
  <joint name="f4_proximal" type="revolute">
    <parent link="hand_base"/><child link="f4_base"/><origin xyz="0.052264 0.026986 0.10262" rpy="0.54704 -0.982373 -0.578402"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="10"/>
    <dynamics damping="0"/>
  </joint>
  <transmission name="f4_proximal_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="f4_proximal"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="f4_proximal_actuator"/></transmission>
  <link name="f4_knuckle">
    <inertial><origin xyz="0.0375 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="5.8091e-06" ixy="0" ixz="0" iyy="4.8791e-05" iyz="0" izz="4.8791e-05"/></inertial>
    <visual name="f4_knuckle_visual_0"><origin xyz="0.0375 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.011" length="0.059"/></geometry><material><color rgba="0.75 0.75 0.78 1"/></material></visual>
    <collision name="f4_knuckle_collision_0"><origin xyz="0.0375 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.011" length="0.059"/></geometry></collision>
  </link>
  <joint name="f4_knuckle" type="revolute">
    <parent link="f4_base"/><child link="f4_knuckle"/><origin xyz="0 0 0" rpy="1.5708 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.34" upper="1.5" effort="1" velocity="10"/>
    <dynamics damping="0"/>
  </joint>
  <transmission name="f4_knuckle_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="f4_knuckle"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="f4_knuckle_actuator"/></transmission>
  <link name="f4_middle">
    <inertial><origin xyz="0.02 0 0" rpy="0 0 0"/><mass value="0.075"/><inertia ixx="3.50806e-06" ixy="0" ixz="0" iyy="1.28395e-05" iyz="0" izz="1.28395e-05"/></inertial>
    <visual name="f4_middle_visual_0"><origin xyz="0.02 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.01" length="0.028"/></geometry><material><color rgba="0.75 0.75 0.78 1"/></material></visual>
    <collision name="f4_middle_collision_0"><origin xyz="0.02 0 0" rpy="0 1.5708 0"/><geometry><capsule radius="0.01" length="0.028"/></geometry></collision>
  </link>
  <joint name="f4_middle" type="revolute">
    <parent link="f4_knuckle"/><child link="f4_middle"/><origin xyz="0.075 0 0" rpy="0 -0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.13" upper="1.7" effort="1" velocity="10"/>
    <dynamics damping="0"/>
  </joint>
  <transmission name="f4_middle_transmission"><type>transmission_interface/SimpleTransmission</type>
    <joint name="f4_middle"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="f4_middle_actuator"/></transmission>
  <link name="f4_distal">
    <inertial><origin xyz="0 0.0175 0" rpy="0 0 0"/><mass value="0.025"/><inertia ixx="3.60445e-06" ixy="0" ixz="0" iyy="1.05225e-06" iyz="0" izz="3.60445e-06"/></inertial>
    <visual name="f4_distal_visual_0"><origin xyz="0 0.0175 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.0095" length="0.025"/></geometry><material><color rgba="0.85 0.55 0.2 1"/></material></visual>
    <collision name="f4_distal_collision_0"><origin xyz="0 0.0175 0" rpy="-0.785398 -1.5708 -0.785398"/><geometry><capsule radius="0.0095" length="0.025"/></geometry></collision>
  </link>
  <joint name="f4_distal" type="revolute">
    <parent link="f4_middle"/><child link="f4_distal"/><origin xyz="0.04 0 0" rpy="0 0 -1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.13" upper="1.7" velocity="10"/>
    <dynamics damping="0"/>
    <mimic joint="f4_middle" multiplier="1" offset="0"/>
  </joint>
  <drake:collision_filter_group name="hand_internal">
    <drake:member link="hand_base"/>
    <drake:member link="f1_base"/>
    <drake:member link="f1_knuckle"/>
    <drake:member link="f1_middle"/>
    <drake:member link="f1_distal"/>
    <drake:member link="f2_base"/>
    <drake:member link="f2_knuckle"/>
    <drake:member link="f2_middle"/>
    <drake:member link="f2_distal"/>
    <drake:member link="f3_base"/>
    <drake:member link="f3_knuckle"/>
    <drake:member link="f3_middle"/>
    <drake:member link="f3_distal"/>
    <drake:member link="f4_base"/>
    <drake:member link="f4_knuckle"/>
    <drake:member link="f4_middle"/>
    <drake:member link="f4_distal"/>
    <drake:ignored_collision_filter_group name="hand_internal"/>
  </drake:collision_filter_group>
</robot>
