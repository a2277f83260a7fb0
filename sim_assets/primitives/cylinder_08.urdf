<?xml version="1.0"?>
<robot name="cylinder_08">
  <link name="cylinder_08">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.03185"/>
      <inertia ixx="8.477e-06" ixy="0" ixz="0" iyy="8.477e-06" iyz="0" izz="7.760e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_08.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.76 0.85 0.39 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_08.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
