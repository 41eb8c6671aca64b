<?xml version="1.0"?>
<!-- RABBIT as built, written to match rabbit/models/rabbit.toml (the same numbers).
     Sources: C. Chevallereau et al., "RABBIT: a testbed for advanced control theory",
     IEEE Control Systems Magazine 23(5):57-79, 2003, Table 1; E. R. Westervelt et al.,
     "Feedback Control of Dynamic Bipedal Robot Locomotion", CRC Press 2007, Table 6.3.
     Torso-rooted, no floating base: the planar base (x, z, rotation about y) is added by
     the importer (rabbit_codegen.urdf), as FROST does. Joints turn about y; in the zero pose
     the torso points up (+z) from the hips at the torso's origin and the legs hang down (-z).
     Each link's inertia about its COM is given on all three axes; only iyy (about the joint
     axis) enters the planar dynamics. The transmissions' motorInertia and
     mechanicalReduction (RS420J motors, gear ratio 50) give the reflected inertia J_r N^2,
     which, as in rabbit.toml, the model does not include by default. -->
<robot name="rabbit">
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.24" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="1.33" ixy="0" ixz="0" iyy="1.33" iyz="0" izz="1.33"/>
    </inertial>
  </link>
  <link name="head">
  </link>
  <joint name="head_fixed" type="fixed">
    <parent link="torso"/>
    <child link="head"/>
    <origin xyz="0 0 0.625" rpy="0 0 0"/>
  </joint>
  <link name="left_thigh">
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="6.8"/>
      <inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.47"/>
    </inertial>
  </link>
  <link name="left_shin">
    <inertial>
      <origin xyz="0 0 -0.24" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.2"/>
    </inertial>
  </link>
  <link name="left_foot">
  </link>
  <joint name="left_hip" type="revolute">
    <parent link="torso"/>
    <child link="left_thigh"/>
    <origin xyz="0 0 0.0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="20"/>
  </joint>
  <joint name="left_knee" type="revolute">
    <parent link="left_thigh"/>
    <child link="left_shin"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="20"/>
  </joint>
  <joint name="left_ankle_fixed" type="fixed">
    <parent link="left_shin"/>
    <child link="left_foot"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
  </joint>
  <link name="right_thigh">
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="6.8"/>
      <inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.47"/>
    </inertial>
  </link>
  <link name="right_shin">
    <inertial>
      <origin xyz="0 0 -0.24" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.2"/>
    </inertial>
  </link>
  <link name="right_foot">
  </link>
  <joint name="right_hip" type="revolute">
    <parent link="torso"/>
    <child link="right_thigh"/>
    <origin xyz="0 0 0.0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="20"/>
  </joint>
  <joint name="right_knee" type="revolute">
    <parent link="right_thigh"/>
    <child link="right_shin"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="20"/>
  </joint>
  <joint name="right_ankle_fixed" type="fixed">
    <parent link="right_shin"/>
    <child link="right_foot"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
  </joint>
  <transmission name="left_hip_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="left_hip">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="left_hip_motor">
      <mechanicalReduction>50.0</mechanicalReduction>
      <motorInertia>0.000332</motorInertia>
    </actuator>
  </transmission>
  <transmission name="left_knee_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="left_knee">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="left_knee_motor">
      <mechanicalReduction>50.0</mechanicalReduction>
      <motorInertia>0.000332</motorInertia>
    </actuator>
  </transmission>
  <transmission name="right_hip_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="right_hip">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="right_hip_motor">
      <mechanicalReduction>50.0</mechanicalReduction>
      <motorInertia>0.000332</motorInertia>
    </actuator>
  </transmission>
  <transmission name="right_knee_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="right_knee">
      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>
    </joint>
    <actuator name="right_knee_motor">
      <mechanicalReduction>50.0</mechanicalReduction>
      <motorInertia>0.000332</motorInertia>
    </actuator>
  </transmission>
</robot>
