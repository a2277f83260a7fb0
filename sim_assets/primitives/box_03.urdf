<?xml version="1.0"?>
<robot name="box_03">
  <link name="box_03">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01551"/>
      <inertia ixx="2.653e-06" ixy="0" ixz="0" iyy="2.215e-06" iyz="0" izz="3.083e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_03.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.29 0.67 0.65 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_03.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
