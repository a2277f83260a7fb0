<?xml version="1.0"?>
<robot name="box_09">
  <link name="box_09">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01969"/>
      <inertia ixx="4.472e-06" ixy="0" ixz="0" iyy="5.197e-06" iyz="0" izz="2.945e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_09.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.76 0.36 0.24 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_09.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
