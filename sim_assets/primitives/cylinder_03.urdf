<?xml version="1.0"?>
<robot name="cylinder_03">
  <link name="cylinder_03">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.04330"/>
      <inertia ixx="1.832e-05" ixy="0" ixz="0" iyy="1.832e-05" iyz="0" izz="9.783e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_03.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.90 0.86 0.52 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_03.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
