<?xml version="1.0"?>
<robot name="box_01">
  <link name="box_01">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.05384"/>
      <inertia ixx="2.183e-05" ixy="0" ixz="0" iyy="1.977e-05" iyz="0" izz="1.964e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_01.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.85 0.77 0.20 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_01.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
