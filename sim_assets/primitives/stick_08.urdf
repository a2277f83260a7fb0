<?xml version="1.0"?>
<robot name="stick_08">
  <link name="stick_08">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02288"/>
      <inertia ixx="1.389e-06" ixy="0" ixz="0" iyy="2.815e-05" iyz="0" izz="2.815e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_08.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.53 0.38 0.25 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_08.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
