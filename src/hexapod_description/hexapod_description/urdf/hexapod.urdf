<?xml version="1.0"?>
<robot name="hexapod">
  <!-- Generated from constants.py by the module hexapod_description.assets; do not edit. Regenerate with its write option (see its help). -->
  <link name="base_link" />
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <mass value="2.076" />
      <inertia ixx="0.0075428" ixy="0" ixz="0" iyy="0.0161928" iyz="0" izz="0.02249" />
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.3 0.2 0.06" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.3 0.2 0.06" />
      </geometry>
    </collision>
  </link>
  <joint name="base_joint" type="fixed">
    <parent link="base_link" />
    <child link="torso" />
    <origin xyz="0 0 0" rpy="0 0 0" />
  </joint>
  <link name="imu_link" />
  <joint name="imu_joint" type="fixed">
    <parent link="torso" />
    <child link="imu_link" />
    <origin xyz="0 0 0" rpy="0 0 0" />
  </joint>
  <link name="lf_coxa">
    <inertial>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <mass value="0.102" />
      <inertia ixx="2.1472785e-05" ixy="0" ixz="0" iyy="2.528325e-05" iyz="0" izz="3.2947785e-05" />
    </inertial>
    <visual>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.0465 0.0414 0.0285" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.0465 0.0414 0.0285" />
      </geometry>
    </collision>
  </link>
  <joint name="lf_base" type="revolute">
    <parent link="torso" />
    <child link="lf_coxa" />
    <origin xyz="0.15 0.1 0" rpy="0 0 0.7853981634" />
    <axis xyz="0 0 1" />
    <limit lower="-0.9" upper="0.9" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="lf_femur">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0" />
      <mass value="0.112" />
      <inertia ixx="1.837033333e-05" ixy="0" ixz="0" iyy="0.0001009143333" iyz="0" izz="0.0001041226667" />
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.570796327 0" />
      <geometry>
        <cylinder radius="0.014" length="0.1" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.05 0 0" rpy="0 1.570796327 0" />
      <geometry>
        <cylinder radius="0.014" length="0.1" />
      </geometry>
    </collision>
  </link>
  <joint name="lf_shoulder" type="revolute">
    <parent link="lf_coxa" />
    <child link="lf_femur" />
    <origin xyz="0.04 0 0" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="-1.5" upper="1.5" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="lf_tibia">
    <inertial>
      <origin xyz="0 0 -0.0725" rpy="0 0 0" />
      <mass value="0.04" />
      <inertia ixx="8.154650535e-05" ixy="0" ixz="0" iyy="8.154650535e-05" iyz="0" izz="1.262458244e-06" />
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0625" rpy="0 3.141592654 0" />
      <geometry>
        <cylinder radius="0.008" length="0.125" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0625" rpy="0 3.141592654 0" />
      <geometry>
        <cylinder radius="0.008" length="0.125" />
      </geometry>
    </collision>
  </link>
  <joint name="lf_elbow" type="revolute">
    <parent link="lf_femur" />
    <child link="lf_tibia" />
    <origin xyz="0.1 0 0" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="-1.5" upper="2" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="lf_foot">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.01" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.01" />
      </geometry>
    </collision>
  </link>
  <joint name="lf_foot_joint" type="fixed">
    <parent link="lf_tibia" />
    <child link="lf_foot" />
    <origin xyz="0 0 -0.145" rpy="0 0 0" />
  </joint>
  <link name="lm_coxa">
    <inertial>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <mass value="0.102" />
      <inertia ixx="2.1472785e-05" ixy="0" ixz="0" iyy="2.528325e-05" iyz="0" izz="3.2947785e-05" />
    </inertial>
    <visual>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.0465 0.0414 0.0285" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.0465 0.0414 0.0285" />
      </geometry>
    </collision>
  </link>
  <joint name="lm_base" type="revolute">
    <parent link="torso" />
    <child link="lm_coxa" />
    <origin xyz="0 0.1 0" rpy="0 0 1.570796327" />
    <axis xyz="0 0 1" />
    <limit lower="-0.9" upper="0.9" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="lm_femur">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0" />
      <mass value="0.112" />
      <inertia ixx="1.837033333e-05" ixy="0" ixz="0" iyy="0.0001009143333" iyz="0" izz="0.0001041226667" />
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.570796327 0" />
      <geometry>
        <cylinder radius="0.014" length="0.1" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.05 0 0" rpy="0 1.570796327 0" />
      <geometry>
        <cylinder radius="0.014" length="0.1" />
      </geometry>
    </collision>
  </link>
  <joint name="lm_shoulder" type="revolute">
    <parent link="lm_coxa" />
    <child link="lm_femur" />
    <origin xyz="0.04 0 0" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="-1.5" upper="1.5" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="lm_tibia">
    <inertial>
      <origin xyz="0 0 -0.0725" rpy="0 0 0" />
      <mass value="0.04" />
      <inertia ixx="8.154650535e-05" ixy="0" ixz="0" iyy="8.154650535e-05" iyz="0" izz="1.262458244e-06" />
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0625" rpy="0 3.141592654 0" />
      <geometry>
        <cylinder radius="0.008" length="0.125" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0625" rpy="0 3.141592654 0" />
      <geometry>
        <cylinder radius="0.008" length="0.125" />
      </geometry>
    </collision>
  </link>
  <joint name="lm_elbow" type="revolute">
    <parent link="lm_femur" />
    <child link="lm_tibia" />
    <origin xyz="0.1 0 0" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="-1.5" upper="2" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="lm_foot">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.01" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.01" />
      </geometry>
    </collision>
  </link>
  <joint name="lm_foot_joint" type="fixed">
    <parent link="lm_tibia" />
    <child link="lm_foot" />
    <origin xyz="0 0 -0.145" rpy="0 0 0" />
  </joint>
  <link name="lr_coxa">
    <inertial>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <mass value="0.102" />
      <inertia ixx="2.1472785e-05" ixy="0" ixz="0" iyy="2.528325e-05" iyz="0" izz="3.2947785e-05" />
    </inertial>
    <visual>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.0465 0.0414 0.0285" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.0465 0.0414 0.0285" />
      </geometry>
    </collision>
  </link>
  <joint name="lr_base" type="revolute">
    <parent link="torso" />
    <child link="lr_coxa" />
    <origin xyz="-0.15 0.1 0" rpy="0 0 2.35619449" />
    <axis xyz="0 0 1" />
    <limit lower="-0.9" upper="0.9" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="lr_femur">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0" />
      <mass value="0.112" />
      <inertia ixx="1.837033333e-05" ixy="0" ixz="0" iyy="0.0001009143333" iyz="0" izz="0.0001041226667" />
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.570796327 0" />
      <geometry>
        <cylinder radius="0.014" length="0.1" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.05 0 0" rpy="0 1.570796327 0" />
      <geometry>
        <cylinder radius="0.014" length="0.1" />
      </geometry>
    </collision>
  </link>
  <joint name="lr_shoulder" type="revolute">
    <parent link="lr_coxa" />
    <child link="lr_femur" />
    <origin xyz="0.04 0 0" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="-1.5" upper="1.5" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="lr_tibia">
    <inertial>
      <origin xyz="0 0 -0.0725" rpy="0 0 0" />
      <mass value="0.04" />
      <inertia ixx="8.154650535e-05" ixy="0" ixz="0" iyy="8.154650535e-05" iyz="0" izz="1.262458244e-06" />
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0625" rpy="0 3.141592654 0" />
      <geometry>
        <cylinder radius="0.008" length="0.125" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0625" rpy="0 3.141592654 0" />
      <geometry>
        <cylinder radius="0.008" length="0.125" />
      </geometry>
    </collision>
  </link>
  <joint name="lr_elbow" type="revolute">
    <parent link="lr_femur" />
    <child link="lr_tibia" />
    <origin xyz="0.1 0 0" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="-1.5" upper="2" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="lr_foot">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.01" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.01" />
      </geometry>
    </collision>
  </link>
  <joint name="lr_foot_joint" type="fixed">
    <parent link="lr_tibia" />
    <child link="lr_foot" />
    <origin xyz="0 0 -0.145" rpy="0 0 0" />
  </joint>
  <link name="rf_coxa">
    <inertial>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <mass value="0.102" />
      <inertia ixx="2.1472785e-05" ixy="0" ixz="0" iyy="2.528325e-05" iyz="0" izz="3.2947785e-05" />
    </inertial>
    <visual>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.0465 0.0414 0.0285" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.0465 0.0414 0.0285" />
      </geometry>
    </collision>
  </link>
  <joint name="rf_base" type="revolute">
    <parent link="torso" />
    <child link="rf_coxa" />
    <origin xyz="0.15 -0.1 0" rpy="0 0 -0.7853981634" />
    <axis xyz="0 0 1" />
    <limit lower="-0.9" upper="0.9" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="rf_femur">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0" />
      <mass value="0.112" />
      <inertia ixx="1.837033333e-05" ixy="0" ixz="0" iyy="0.0001009143333" iyz="0" izz="0.0001041226667" />
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.570796327 0" />
      <geometry>
        <cylinder radius="0.014" length="0.1" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.05 0 0" rpy="0 1.570796327 0" />
      <geometry>
        <cylinder radius="0.014" length="0.1" />
      </geometry>
    </collision>
  </link>
  <joint name="rf_shoulder" type="revolute">
    <parent link="rf_coxa" />
    <child link="rf_femur" />
    <origin xyz="0.04 0 0" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="-1.5" upper="1.5" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="rf_tibia">
    <inertial>
      <origin xyz="0 0 -0.0725" rpy="0 0 0" />
      <mass value="0.04" />
      <inertia ixx="8.154650535e-05" ixy="0" ixz="0" iyy="8.154650535e-05" iyz="0" izz="1.262458244e-06" />
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0625" rpy="0 3.141592654 0" />
      <geometry>
        <cylinder radius="0.008" length="0.125" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0625" rpy="0 3.141592654 0" />
      <geometry>
        <cylinder radius="0.008" length="0.125" />
      </geometry>
    </collision>
  </link>
  <joint name="rf_elbow" type="revolute">
    <parent link="rf_femur" />
    <child link="rf_tibia" />
    <origin xyz="0.1 0 0" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="-1.5" upper="2" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="rf_foot">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.01" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.01" />
      </geometry>
    </collision>
  </link>
  <joint name="rf_foot_joint" type="fixed">
    <parent link="rf_tibia" />
    <child link="rf_foot" />
    <origin xyz="0 0 -0.145" rpy="0 0 0" />
  </joint>
  <link name="rm_coxa">
    <inertial>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <mass value="0.102" />
      <inertia ixx="2.1472785e-05" ixy="0" ixz="0" iyy="2.528325e-05" iyz="0" izz="3.2947785e-05" />
    </inertial>
    <visual>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.0465 0.0414 0.0285" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.0465 0.0414 0.0285" />
      </geometry>
    </collision>
  </link>
  <joint name="rm_base" type="revolute">
    <parent link="torso" />
    <child link="rm_coxa" />
    <origin xyz="0 -0.1 0" rpy="0 0 -1.570796327" />
    <axis xyz="0 0 1" />
    <limit lower="-0.9" upper="0.9" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="rm_femur">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0" />
      <mass value="0.112" />
      <inertia ixx="1.837033333e-05" ixy="0" ixz="0" iyy="0.0001009143333" iyz="0" izz="0.0001041226667" />
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.570796327 0" />
      <geometry>
        <cylinder radius="0.014" length="0.1" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.05 0 0" rpy="0 1.570796327 0" />
      <geometry>
        <cylinder radius="0.014" length="0.1" />
      </geometry>
    </collision>
  </link>
  <joint name="rm_shoulder" type="revolute">
    <parent link="rm_coxa" />
    <child link="rm_femur" />
    <origin xyz="0.04 0 0" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="-1.5" upper="1.5" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="rm_tibia">
    <inertial>
      <origin xyz="0 0 -0.0725" rpy="0 0 0" />
      <mass value="0.04" />
      <inertia ixx="8.154650535e-05" ixy="0" ixz="0" iyy="8.154650535e-05" iyz="0" izz="1.262458244e-06" />
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0625" rpy="0 3.141592654 0" />
      <geometry>
        <cylinder radius="0.008" length="0.125" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0625" rpy="0 3.141592654 0" />
      <geometry>
        <cylinder radius="0.008" length="0.125" />
      </geometry>
    </collision>
  </link>
  <joint name="rm_elbow" type="revolute">
    <parent link="rm_femur" />
    <child link="rm_tibia" />
    <origin xyz="0.1 0 0" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="-1.5" upper="2" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="rm_foot">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.01" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.01" />
      </geometry>
    </collision>
  </link>
  <joint name="rm_foot_joint" type="fixed">
    <parent link="rm_tibia" />
    <child link="rm_foot" />
    <origin xyz="0 0 -0.145" rpy="0 0 0" />
  </joint>
  <link name="rr_coxa">
    <inertial>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <mass value="0.102" />
      <inertia ixx="2.1472785e-05" ixy="0" ixz="0" iyy="2.528325e-05" iyz="0" izz="3.2947785e-05" />
    </inertial>
    <visual>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.0465 0.0414 0.0285" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.027 0 0" rpy="0 0 0" />
      <geometry>
        <box size="0.0465 0.0414 0.0285" />
      </geometry>
    </collision>
  </link>
  <joint name="rr_base" type="revolute">
    <parent link="torso" />
    <child link="rr_coxa" />
    <origin xyz="-0.15 -0.1 0" rpy="0 0 -2.35619449" />
    <axis xyz="0 0 1" />
    <limit lower="-0.9" upper="0.9" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="rr_femur">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0" />
      <mass value="0.112" />
      <inertia ixx="1.837033333e-05" ixy="0" ixz="0" iyy="0.0001009143333" iyz="0" izz="0.0001041226667" />
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 1.570796327 0" />
      <geometry>
        <cylinder radius="0.014" length="0.1" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0.05 0 0" rpy="0 1.570796327 0" />
      <geometry>
        <cylinder radius="0.014" length="0.1" />
      </geometry>
    </collision>
  </link>
  <joint name="rr_shoulder" type="revolute">
    <parent link="rr_coxa" />
    <child link="rr_femur" />
    <origin xyz="0.04 0 0" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="-1.5" upper="1.5" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="rr_tibia">
    <inertial>
      <origin xyz="0 0 -0.0725" rpy="0 0 0" />
      <mass value="0.04" />
      <inertia ixx="8.154650535e-05" ixy="0" ixz="0" iyy="8.154650535e-05" iyz="0" izz="1.262458244e-06" />
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0625" rpy="0 3.141592654 0" />
      <geometry>
        <cylinder radius="0.008" length="0.125" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0625" rpy="0 3.141592654 0" />
      <geometry>
        <cylinder radius="0.008" length="0.125" />
      </geometry>
    </collision>
  </link>
  <joint name="rr_elbow" type="revolute">
    <parent link="rr_femur" />
    <child link="rr_tibia" />
    <origin xyz="0.1 0 0" rpy="0 0 0" />
    <axis xyz="0 1 0" />
    <limit lower="-1.5" upper="2" effort="3.8" velocity="4.50294947" />
    <dynamics damping="0.02" friction="0.1" />
  </joint>
  <link name="rr_foot">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.01" />
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <geometry>
        <sphere radius="0.01" />
      </geometry>
    </collision>
  </link>
  <joint name="rr_foot_joint" type="fixed">
    <parent link="rr_tibia" />
    <child link="rr_foot" />
    <origin xyz="0 0 -0.145" rpy="0 0 0" />
  </joint>
</robot>
