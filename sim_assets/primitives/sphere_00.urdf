<?xml version="1.0"?>
<robot name="sphere_00">
  <link name="sphere_00">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02731"/>
      <inertia ixx="6.051e-06" ixy="0" ixz="0" iyy="6.051e-06" iyz="0" izz="6.051e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="sphere_00.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.50 0.54 0.88 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="sphere_00.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
