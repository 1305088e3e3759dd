<?xml version="1.0"?>
<!-- A Jackal-like skid-steer base (Clearpath Jackal: 508 x 430 x 250 mm, 17 kg, wheel radius 0.098 m,
     track 0.376 m, wheelbase 0.262 m) with an RPLidar-A2-like planar lidar on its top plate.
     base_link lies on the ground under the chassis centre (REP 105 footprint convention), x forward.
     Only the chassis has collision geometry: it covers the wheels, so it is the robot's footprint. -->
<robot name="jackal">
  <material name="yellow"><color rgba="0.95 0.75 0.05 1"/></material>
  <material name="black"><color rgba="0.1 0.1 0.1 1"/></material>
  <material name="grey"><color rgba="0.4 0.4 0.45 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><box size="0.420 0.310 0.184"/></geometry>
      <material name="yellow"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><box size="0.508 0.430 0.200"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="15.092"/>
      <inertia ixx="0.3136" ixy="0" ixz="0" iyy="0.3922" iyz="0" izz="0.4485"/>
    </inertial>
  </link>

  <link name="front_left_wheel_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.098" length="0.04"/></geometry>
      <material name="black"/>
    </visual>
    <inertial>
      <mass value="0.477"/>
      <inertia ixx="0.0013" ixy="0" ixz="0" iyy="0.0024" iyz="0" izz="0.0013"/>
    </inertial>
  </link>
  <joint name="front_left_wheel" type="continuous">
    <parent link="base_link"/>
    <child link="front_left_wheel_link"/>
    <origin xyz="0.131 0.188 0.098" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="front_right_wheel_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.098" length="0.04"/></geometry>
      <material name="black"/>
    </visual>
    <inertial>
      <mass value="0.477"/>
      <inertia ixx="0.0013" ixy="0" ixz="0" iyy="0.0024" iyz="0" izz="0.0013"/>
    </inertial>
  </link>
  <joint name="front_right_wheel" type="continuous">
    <parent link="base_link"/>
    <child link="front_right_wheel_link"/>
    <origin xyz="0.131 -0.188 0.098" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="rear_left_wheel_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.098" length="0.04"/></geometry>
      <material name="black"/>
    </visual>
    <inertial>
      <mass value="0.477"/>
      <inertia ixx="0.0013" ixy="0" ixz="0" iyy="0.0024" iyz="0" izz="0.0013"/>
    </inertial>
  </link>
  <joint name="rear_left_wheel" type="continuous">
    <parent link="base_link"/>
    <child link="rear_left_wheel_link"/>
    <origin xyz="-0.131 0.188 0.098" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="rear_right_wheel_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.098" length="0.04"/></geometry>
      <material name="black"/>
    </visual>
    <inertial>
      <mass value="0.477"/>
      <inertia ixx="0.0013" ixy="0" ixz="0" iyy="0.0024" iyz="0" izz="0.0013"/>
    </inertial>
  </link>
  <joint name="rear_right_wheel" type="continuous">
    <parent link="base_link"/>
    <child link="rear_right_wheel_link"/>
    <origin xyz="-0.131 -0.188 0.098" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="laser">
    <visual>
      <origin xyz="0 0 -0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.038" length="0.041"/></geometry>
      <material name="grey"/>
    </visual>
    <inertial>
      <mass value="0.19"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <!-- The scan plane: 3 cm above the 25 cm top plate, so rays never hit the robot itself. -->
  <joint name="laser_mount" type="fixed">
    <parent link="base_link"/>
    <child link="laser"/>
    <origin xyz="0.12 0 0.28" rpy="0 0 0"/>
  </joint>
</robot>
