<?xml version="1.0"?>
<robot name="box_07">
  <link name="box_07">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.03127"/>
      <inertia ixx="7.660e-06" ixy="0" ixz="0" iyy="9.725e-06" iyz="0" izz="7.919e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_07.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.82 0.36 0.64 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_07.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
