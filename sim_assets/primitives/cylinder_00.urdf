<?xml version="1.0"?>
<robot name="cylinder_00">
  <link name="cylinder_00">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02752"/>
      <inertia ixx="6.675e-06" ixy="0" ixz="0" iyy="6.675e-06" iyz="0" izz="6.038e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_00.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.26 0.61 0.41 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_00.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
