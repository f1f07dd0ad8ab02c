<?xml version="1.0"?>
<!--
  The antibacklash mechanism of antibacklash_ros (geometry of the paper's Table 1).
  z up, the rack along x. The rack lies at the bottom with its pitch line at z = 0;
  pinions 2 and 3 stand on it 64 mm apart; pinion 1, pushed down by the adjusting
  screw, meshes with both from above (centre distances 48 mm = 2 R, R = 24 mm).

  Joint names and senses are those of the twin's joint_states:
    pinion1_joint  rotation about +y               theta1 [rad]
    pinion2_joint  rotation about -y (opposite)    theta2 [rad]
    pinion3_joint  rotation about -y (opposite)    theta3 [rad]
    rack_joint     translation along +x            x [m]
  With these axes rigid motion is R theta1 = R theta2 = R theta3 = x: the model's
  kinematic positive senses, in which pinions 2 and 3 physically turn opposite to pinion 1.
  The pinions are continuous (unlimited revolute) joints; the rack's limits are wide
  because the paper's constant-speed case runs the rack at 2.5 m/s without end.
-->
<robot name="antibacklash">
  <material name="steel">
    <color rgba="0.62 0.64 0.68 1.0"/>
  </material>
  <material name="driver">
    <color rgba="0.85 0.45 0.15 1.0"/>
  </material>
  <material name="marker">
    <color rgba="0.1 0.1 0.1 1.0"/>
  </material>

  <link name="base_link"/>

  <!-- Rack: 150 mm long, 32 mm high, 20 mm face width; pitch line 2 mm (one addendum) below its top. -->
  <link name="rack_link">
    <visual>
      <origin xyz="0 0 -0.014" rpy="0 0 0"/>
      <geometry>
        <box size="0.150 0.020 0.032"/>
      </geometry>
      <material name="steel"/>
    </visual>
    <visual>
      <origin xyz="0.070 0 -0.014" rpy="0 0 0"/>
      <geometry>
        <box size="0.004 0.021 0.028"/>
      </geometry>
      <material name="marker"/>
    </visual>
    <inertial>
      <origin xyz="0 0 -0.014" rpy="0 0 0"/>
      <mass value="0.683"/>
      <inertia ixx="8.105e-05" ixy="0" ixz="0" iyy="1.3389e-03" iyz="0" izz="1.3034e-03"/>
    </inertial>
  </link>

  <joint name="rack_joint" type="prismatic">
    <parent link="base_link"/>
    <child link="rack_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000.0" upper="1000.0" effort="100000.0" velocity="100.0"/>
  </joint>

  <!-- Pinions: pitch diameter 48 mm, face width 20 mm, 0.222 kg; a disc along y with a radial marker. -->
  <link name="pinion1_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.024" length="0.020"/>
      </geometry>
      <material name="driver"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.012" rpy="0 0 0"/>
      <geometry>
        <box size="0.004 0.021 0.024"/>
      </geometry>
      <material name="marker"/>
    </visual>
    <inertial>
      <mass value="0.222"/>
      <inertia ixx="3.937e-05" ixy="0" ixz="0" iyy="6.394e-05" iyz="0" izz="3.937e-05"/>
    </inertial>
  </link>

  <joint name="pinion1_joint" type="continuous">
    <parent link="base_link"/>
    <child link="pinion1_link"/>
    <origin xyz="0 0 0.0597771" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="pinion2_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.024" length="0.020"/>
      </geometry>
      <material name="steel"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.012" rpy="0 0 0"/>
      <geometry>
        <box size="0.004 0.021 0.024"/>
      </geometry>
      <material name="marker"/>
    </visual>
    <inertial>
      <mass value="0.222"/>
      <inertia ixx="3.937e-05" ixy="0" ixz="0" iyy="6.394e-05" iyz="0" izz="3.937e-05"/>
    </inertial>
  </link>

  <joint name="pinion2_joint" type="continuous">
    <parent link="base_link"/>
    <child link="pinion2_link"/>
    <origin xyz="-0.032 0 0.024" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
  </joint>

  <link name="pinion3_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.024" length="0.020"/>
      </geometry>
      <material name="steel"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.012" rpy="0 0 0"/>
      <geometry>
        <box size="0.004 0.021 0.024"/>
      </geometry>
      <material name="marker"/>
    </visual>
    <inertial>
      <mass value="0.222"/>
      <inertia ixx="3.937e-05" ixy="0" ixz="0" iyy="6.394e-05" iyz="0" izz="3.937e-05"/>
    </inertial>
  </link>

  <joint name="pinion3_joint" type="continuous">
    <parent link="base_link"/>
    <child link="pinion3_link"/>
    <origin xyz="0.032 0 0.024" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
  </joint>
</robot>
