<?xml version="1.0"?>
<robot name="stick_05">
  <link name="stick_05">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.00710"/>
      <inertia ixx="1.895e-07" ixy="0" ixz="0" iyy="4.325e-06" iyz="0" izz="4.325e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_05.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.60 0.48 0.89 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_05.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
