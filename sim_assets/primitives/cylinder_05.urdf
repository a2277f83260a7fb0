<?xml version="1.0"?>
<robot name="cylinder_05">
  <link name="cylinder_05">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.06891"/>
      <inertia ixx="3.621e-05" ixy="0" ixz="0" iyy="3.621e-05" iyz="0" izz="2.306e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_05.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.85 0.28 0.71 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_05.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
