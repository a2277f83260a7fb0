<?xml version="1.0"?>
<robot name="box_00">
  <link name="box_00">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01880"/>
      <inertia ixx="2.614e-06" ixy="0" ixz="0" iyy="4.368e-06" iyz="0" izz="4.725e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_00.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.21 0.77 0.84 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_00.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
