<?xml version="1.0"?>
<robot name="bar_00">
  <link name="bar_00">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01281"/>
      <inertia ixx="6.939e-07" ixy="0" ixz="0" iyy="7.006e-06" iyz="0" izz="7.073e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_00.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.34 0.60 0.62 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_00.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
