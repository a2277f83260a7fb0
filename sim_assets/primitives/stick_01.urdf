<?xml version="1.0"?>
<robot name="stick_01">
  <link name="stick_01">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01101"/>
      <inertia ixx="4.044e-07" ixy="0" ixz="0" iyy="8.572e-06" iyz="0" izz="8.572e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_01.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.67 0.45 0.43 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_01.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
