<?xml version="1.0"?>
<robot name="bar_01">
  <link name="bar_01">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01599"/>
      <inertia ixx="7.248e-07" ixy="0" ixz="0" iyy="1.882e-05" iyz="0" izz="1.886e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_01.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.72 0.32 0.47 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_01.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
