<?xml version="1.0"?>
<robot name="bar_03">
  <link name="bar_03">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.04729"/>
      <inertia ixx="6.580e-06" ixy="0" ixz="0" iyy="5.466e-05" iyz="0" izz="5.571e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_03.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.29 0.25 0.25 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_03.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
