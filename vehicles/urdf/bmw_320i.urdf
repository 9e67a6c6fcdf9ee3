<?xml version="1.0"?>
<!-- tvapf vehicle: CommonRoad's vehicle type 2 (BMW 320i, "Vehicle Models of CommonRoad"):
     4.508 x 1.61 m, wheelbase 2.578 m (CoG 1.422 m ahead of the rear axle), 1093 kg,
     steering within +-1.066 rad at up to 0.4 rad/s; front-wheel drive.
     Its kinematic limits are a sporty driver's, not the paper's comfort bounds:
     CommonRoad's benchmarks need more (README, "CommonRoad scenarios").
     Frame: the chassis link's origin is the centre of the rear axle on the
     ground, X forward, Y left, Z up (REP 103). Units SI, angles in rad.
     The <tvapf> element holds what URDF has no place for; see README.md. -->
<robot name="bmw_320i">
  <material name="body"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="tyre"><color rgba="0.08 0.08 0.08 1"/></material>
  <link name="chassis">
    <inertial>
      <!-- centre of mass relative to the rear-axle centre -->
      <origin xyz="1.422 0 0.55" rpy="0 0 0"/>
      <mass value="1093"/>
      <inertia ixx="400" ixy="0" ixz="0" iyy="1700" iyz="0" izz="1792"/>
    </inertial>
    <visual>
      <origin xyz="1.422 0 0.76" rpy="0 0 0"/>
      <geometry><box size="4.508 1.61 1.12"/></geometry>
      <material name="body"/>
    </visual>
    <!-- the collision box is the footprint the audit checks -->
    <collision>
      <origin xyz="1.422 0 0.76" rpy="0 0 0"/>
      <geometry><box size="4.508 1.61 1.12"/></geometry>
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
    <origin xyz="2.578 0.7 0.32" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <!-- steering angle limits [rad] and steering rate [rad/s]: CommonRoad's BMW 320i -->
    <limit lower="-1.066" upper="1.066" effort="2000" velocity="0.4"/>
  </joint>
  <link name="wheel_fl">
    <inertial>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <mass value="20"/>
      <inertia ixx="0.593" ixy="0" ixz="0" iyy="0.593" iyz="0" izz="1.024"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.32" length="0.22"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.32" length="0.22"/></geometry>
    </collision>
  </link>
  <joint name="front_left_wheel" type="continuous">
    <parent link="steer_fl"/>
    <child link="wheel_fl"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- effort: peak drive torque at this wheel [N m]; 0 = not driven -->
    <limit effort="1400" velocity="60"/>
  </joint>
  <link name="wheel_rl">
    <inertial>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <mass value="20"/>
      <inertia ixx="0.593" ixy="0" ixz="0" iyy="0.593" iyz="0" izz="1.024"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.32" length="0.22"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.32" length="0.22"/></geometry>
    </collision>
  </link>
  <joint name="rear_left_wheel" type="continuous">
    <parent link="chassis"/>
    <child link="wheel_rl"/>
    <origin xyz="0 0.7 0.32" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" velocity="60"/>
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
    <origin xyz="2.578 -0.7 0.32" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <!-- steering angle limits [rad] and steering rate [rad/s]: CommonRoad's BMW 320i -->
    <limit lower="-1.066" upper="1.066" effort="2000" velocity="0.4"/>
  </joint>
  <link name="wheel_fr">
    <inertial>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <mass value="20"/>
      <inertia ixx="0.593" ixy="0" ixz="0" iyy="0.593" iyz="0" izz="1.024"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.32" length="0.22"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.32" length="0.22"/></geometry>
    </collision>
  </link>
  <joint name="front_right_wheel" type="continuous">
    <parent link="steer_fr"/>
    <child link="wheel_fr"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- effort: peak drive torque at this wheel [N m]; 0 = not driven -->
    <limit effort="1400" velocity="60"/>
  </joint>
  <link name="wheel_rr">
    <inertial>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <mass value="20"/>
      <inertia ixx="0.593" ixy="0" ixz="0" iyy="0.593" iyz="0" izz="1.024"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.32" length="0.22"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.32" length="0.22"/></geometry>
    </collision>
  </link>
  <joint name="rear_right_wheel" type="continuous">
    <parent link="chassis"/>
    <child link="wheel_rr"/>
    <origin xyz="0 -0.7 0.32" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" velocity="60"/>
  </joint>
  <tvapf>
    <!-- speed [m/s], acceleration [m/s^2], jerk [m/s^3], yaw rate [rad/s]: braking and
         accelerating as CommonRoad's model allows at the benchmarks' speeds (its a_max of
         11.5 m/s^2 falls as 11.5 v_switch / v above v_switch = 7.32 m/s: 4.2 m/s^2 at 20 m/s),
         and the yaw rate of 0.8 g lateral at 15 m/s -->
    <kinematic_limits speed_min="0" speed_max="50.8" accel_min="-8" accel_max="4" jerk_min="-20" jerk_max="20" yaw_rate_max="0.5"/>
    <!-- road loads: F = c_rr m g + 0.5 rho c_d A v^2 -->
    <resistance rolling_coefficient="0.012" drag_coefficient="0.29" frontal_area="2.2" air_density="1.225"/>
    <!-- total service-brake force [N] -->
    <brakes max_force="12000" emergency_decel="9"/>
    <!-- tyre-road friction coefficient (friction circle) -->
    <tyres friction="1.0"/>
    <!-- rest length and travel [m], heave natural frequency [Hz], damping ratio -->
    <suspension rest_length="0.35" travel="0.20" frequency="1.4" damping_ratio="0.5"/>
  </tvapf>
</robot>
