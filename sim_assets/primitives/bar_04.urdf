<?xml version="1.0"?>
<robot name="bar_04">
  <link name="bar_04">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.03533"/>
      <inertia ixx="3.715e-06" ixy="0" ixz="0" iyy="3.879e-05" iyz="0" izz="3.897e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_04.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.31 0.67 0.42 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_04.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
