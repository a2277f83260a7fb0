<?xml version="1.0"?>
<robot name="bar_06">
  <link name="bar_06">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01857"/>
      <inertia ixx="1.603e-06" ixy="0" ixz="0" iyy="8.752e-06" iyz="0" izz="8.825e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_06.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.89 0.33 0.87 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_06.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
