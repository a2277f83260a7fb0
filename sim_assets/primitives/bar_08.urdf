<?xml version="1.0"?>
<robot name="bar_08">
  <link name="bar_08">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01332"/>
      <inertia ixx="9.247e-07" ixy="0" ixz="0" iyy="4.989e-06" iyz="0" izz="5.002e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_08.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.43 0.90 0.75 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_08.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
