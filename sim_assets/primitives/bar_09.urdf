<?xml version="1.0"?>
<robot name="bar_09">
  <link name="bar_09">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02334"/>
      <inertia ixx="2.060e-06" ixy="0" ixz="0" iyy="1.633e-05" iyz="0" izz="1.664e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_09.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.26 0.70 0.75 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_09.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
