<?xml version="1.0"?>
<!-- A planar five-link walker that is not RABBIT: lighter, longer thighs, shorter torso.
     Torso-rooted, no base joint (the planar base is added by the importer), joints about y,
     legs along -z in the zero pose. The torso's frame sits at its COM, 0.20 m above the
     hips; a fixed `head` marks its top. The shins have no foot link: their length is that
     of their collision cylinder. -->
<robot name="walker">
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.9" ixy="0" ixz="0" iyy="0.9" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <link name="head"/>
  <joint name="neck" type="fixed">
    <parent link="torso"/>
    <child link="head"/>
    <origin xyz="0 0 0.35"/>
  </joint>
  <link name="l_thigh">
    <inertial>
      <origin xyz="0 0 -0.12"/>
      <mass value="5.5"/>
      <inertia ixx="0.35" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <link name="l_shin">
    <inertial>
      <origin xyz="0 0 -0.22"/>
      <mass value="2.6"/>
      <inertia ixx="0.15" ixy="0" ixz="0" iyy="0.15" iyz="0" izz="0.01"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.2"/>
      <geometry><cylinder radius="0.02" length="0.40"/></geometry>
    </collision>
  </link>
  <link name="r_thigh">
    <inertial>
      <origin xyz="0 0 -0.12"/>
      <mass value="5.5"/>
      <inertia ixx="0.35" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <link name="r_shin">
    <inertial>
      <origin xyz="0 0 -0.22"/>
      <mass value="2.6"/>
      <inertia ixx="0.15" ixy="0" ixz="0" iyy="0.15" iyz="0" izz="0.01"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.2"/>
      <geometry><cylinder radius="0.02" length="0.40"/></geometry>
    </collision>
  </link>
  <joint name="l_hip" type="continuous">
    <parent link="torso"/>
    <child link="l_thigh"/>
    <origin xyz="0 0 -0.20"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="l_knee" type="revolute">
    <parent link="l_thigh"/>
    <child link="l_shin"/>
    <origin xyz="0 0 -0.42"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0" effort="150" velocity="20"/>
  </joint>
  <joint name="r_hip" type="continuous">
    <parent link="torso"/>
    <child link="r_thigh"/>
    <origin xyz="0 0 -0.20"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="r_knee" type="revolute">
    <parent link="r_thigh"/>
    <child link="r_shin"/>
    <origin xyz="0 0 -0.42"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0" effort="150" velocity="20"/>
  </joint>
  <transmission name="l_hip_tr">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_hip"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="l_hip_motor"><mechanicalReduction>40</mechanicalReduction><motorInertia>4e-4</motorInertia></actuator>
  </transmission>
  <transmission name="l_knee_tr">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_knee"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="l_knee_motor"><mechanicalReduction>40</mechanicalReduction><motorInertia>4e-4</motorInertia></actuator>
  </transmission>
  <transmission name="r_hip_tr">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="r_hip"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="r_hip_motor"><mechanicalReduction>40</mechanicalReduction><motorInertia>4e-4</motorInertia></actuator>
  </transmission>
  <transmission name="r_knee_tr">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="r_knee"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="r_knee_motor"><mechanicalReduction>40</mechanicalReduction><motorInertia>4e-4</motorInertia></actuator>
  </transmission>
</robot>
