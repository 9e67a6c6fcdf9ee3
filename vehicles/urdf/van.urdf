<?xml version="1.0"?>
<!-- tvapf vehicle: delivery van, 2400 kg, 5.3 x 2.0 m, wheelbase 3.3 m, rear-wheel drive.
     Frame: the chassis link's origin is the centre of the rear axle on the
     ground, X forward, Y left, Z up (REP 103). Units SI, angles in rad.
     The <tvapf> element holds what URDF has no place for; see README.md. -->
<robot name="van">
  <material name="body"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="tyre"><color rgba="0.08 0.08 0.08 1"/></material>
  <link name="chassis">
    <inertial>
      <!-- centre of mass relative to the rear-axle centre -->
      <origin xyz="1.5 0 0.8" rpy="0 0 0"/>
      <mass value="2400"/>
      <inertia ixx="1150" ixy="0" ixz="0" iyy="5600" iyz="0" izz="5900"/>
    </inertial>
    <visual>
      <origin xyz="1.65 0 1.3" rpy="0 0 0"/>
      <geometry><box size="5.3 2.0 2.0"/></geometry>
      <material name="body"/>
    </visual>
    <!-- the collision box is the footprint the audit checks -->
    <collision>
      <origin xyz="1.65 0 1.3" rpy="0 0 0"/>
      <geometry><box size="5.3 2.0 2.0"/></geometry>
    </collision>
  </link>
  <link name="steer_fl">
    <inertial>
      <mass value="5"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
  </link>
  <joint name="front_left_steering" type="revolute">
    <parent link="chassis"/>
    <child link="steer_fl"/>
    <origin xyz="3.3 0.85 0.35" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <!-- steering angle limits [rad] (24.5 deg) and steering rate [rad/s] -->
    <limit lower="-0.4276057" upper="0.4276057" effort="2000" velocity="0.5"/>
  </joint>
  <link name="wheel_fl">
    <inertial>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <mass value="28"/>
      <inertia ixx="0.992" ixy="0" ixz="0" iyy="0.992" iyz="0" izz="1.715"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.35" length="0.24"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.35" length="0.24"/></geometry>
    </collision>
  </link>
  <joint name="front_left_wheel" type="continuous">
    <parent link="steer_fl"/>
    <child link="wheel_fl"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- effort: peak drive torque at this wheel [N m]; 0 = not driven -->
    <limit effort="0" velocity="60"/>
  </joint>
  <link name="wheel_rl">
    <inertial>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <mass value="28"/>
      <inertia ixx="0.992" ixy="0" ixz="0" iyy="0.992" iyz="0" izz="1.715"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.35" length="0.24"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.35" length="0.24"/></geometry>
    </collision>
  </link>
  <joint name="rear_left_wheel" type="continuous">
    <parent link="chassis"/>
    <child link="wheel_rl"/>
    <origin xyz="0 0.85 0.35" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="2200" velocity="60"/>
  </joint>
  <link name="steer_fr">
    <inertial>
      <mass value="5"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
  </link>
  <joint name="front_right_steering" type="revolute">
    <parent link="chassis"/>
    <child link="steer_fr"/>
    <origin xyz="3.3 -0.85 0.35" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <!-- steering angle limits [rad] (24.5 deg) and steering rate [rad/s] -->
    <limit lower="-0.4276057" upper="0.4276057" effort="2000" velocity="0.5"/>
  </joint>
  <link name="wheel_fr">
    <inertial>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <mass value="28"/>
      <inertia ixx="0.992" ixy="0" ixz="0" iyy="0.992" iyz="0" izz="1.715"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.35" length="0.24"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.35" length="0.24"/></geometry>
    </collision>
  </link>
  <joint name="front_right_wheel" type="continuous">
    <parent link="steer_fr"/>
    <child link="wheel_fr"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- effort: peak drive torque at this wheel [N m]; 0 = not driven -->
    <limit effort="0" velocity="60"/>
  </joint>
  <link name="wheel_rr">
    <inertial>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <mass value="28"/>
      <inertia ixx="0.992" ixy="0" ixz="0" iyy="0.992" iyz="0" izz="1.715"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.35" length="0.24"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.35" length="0.24"/></geometry>
    </collision>
  </link>
  <joint name="rear_right_wheel" type="continuous">
    <parent link="chassis"/>
    <child link="wheel_rr"/>
    <origin xyz="0 -0.85 0.35" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="2200" velocity="60"/>
  </joint>
  <tvapf>
    <!-- Table 1 of the paper: speed [m/s], acceleration [m/s^2], jerk [m/s^3], yaw rate [rad/s] (4.44 deg/s) -->
    <kinematic_limits speed_min="0" speed_max="12.5" accel_min="-0.9" accel_max="0.9" jerk_min="-0.9" jerk_max="0.9" yaw_rate_max="0.0774926"/>
    <resistance rolling_coefficient="0.014" drag_coefficient="0.36" frontal_area="4.0" air_density="1.225"/>
    <brakes max_force="24000"/>
    <tyres friction="0.85"/>
    <suspension rest_length="0.38" travel="0.22" frequency="1.3" damping_ratio="0.5"/>
  </tvapf>
</robot>
