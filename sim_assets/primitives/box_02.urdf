<?xml version="1.0"?>
<robot name="box_02">
  <link name="box_02">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.03351"/>
      <inertia ixx="1.061e-05" ixy="0" ixz="0" iyy="1.757e-05" iyz="0" izz="9.505e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_02.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.32 0.80 0.58 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_02.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
