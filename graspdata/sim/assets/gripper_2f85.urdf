<?xml version="1.0"?>
<!-- A free-floating parallel-jaw gripper with the outer dimensions of a Robotiq 2F-85:
     85 mm stroke, 22 mm wide finger pads, 50 mm long fingers under a 110 x 40 x 40 mm palm.
     Frame: origin between the fingertips (the tool centre point), +z the approach direction,
     +x the closing axis, +y along the finger width. Each finger joint is the distance of its
     inner face from the centre (0 = closed, 0.0425 = fully open). -->
<robot name="gripper_2f85">
  <material name="dark"><color rgba="0.15 0.15 0.17 1"/></material>
  <material name="pad"><color rgba="0.55 0.55 0.6 1"/></material>
  <link name="palm">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.07"/>
      <geometry><box size="0.11 0.04 0.04"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.07"/>
      <geometry><box size="0.11 0.04 0.04"/></geometry>
    </collision>
  </link>
  <link name="finger_left">
    <contact>
      <lateral_friction value="1.0"/>
      <spinning_friction value="0.002"/>
    </contact>
    <inertial>
      <origin xyz="-0.005 0 -0.025"/>
      <mass value="0.02"/>
      <inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.00001" iyz="0" izz="0.00001"/>
    </inertial>
    <visual>
      <origin xyz="-0.005 0 -0.025"/>
      <geometry><box size="0.01 0.022 0.05"/></geometry>
      <material name="pad"/>
    </visual>
    <collision>
      <origin xyz="-0.005 0 -0.025"/>
      <geometry><box size="0.01 0.022 0.05"/></geometry>
    </collision>
  </link>
  <link name="finger_right">
    <contact>
      <lateral_friction value="1.0"/>
      <spinning_friction value="0.002"/>
    </contact>
    <inertial>
      <origin xyz="0.005 0 -0.025"/>
      <mass value="0.02"/>
      <inertia ixx="0.00001" ixy="0" ixz="0" iyy="0.00001" iyz="0" izz="0.00001"/>
    </inertial>
    <visual>
      <origin xyz="0.005 0 -0.025"/>
      <geometry><box size="0.01 0.022 0.05"/></geometry>
      <material name="pad"/>
    </visual>
    <collision>
      <origin xyz="0.005 0 -0.025"/>
      <geometry><box size="0.01 0.022 0.05"/></geometry>
    </collision>
  </link>
  <joint name="left" type="prismatic">
    <parent link="palm"/>
    <child link="finger_left"/>
    <origin xyz="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.0425" effort="40" velocity="0.2"/>
  </joint>
  <joint name="right" type="prismatic">
    <parent link="palm"/>
    <child link="finger_right"/>
    <origin xyz="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.0425" effort="40" velocity="0.2"/>
  </joint>
</robot>
