<?xml version="1.0"?>
<robot name="stick_06">
  <link name="stick_06">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02503"/>
      <inertia ixx="1.662e-06" ixy="0" ixz="0" iyy="3.087e-05" iyz="0" izz="3.087e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_06.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.61 0.69 0.30 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_06.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
