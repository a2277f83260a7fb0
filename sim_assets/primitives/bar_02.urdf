<?xml version="1.0"?>
<robot name="bar_02">
  <link name="bar_02">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01128"/>
      <inertia ixx="6.671e-07" ixy="0" ixz="0" iyy="4.182e-06" iyz="0" izz="4.131e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_02.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.48 0.81 0.53 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_02.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
