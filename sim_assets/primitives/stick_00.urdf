<?xml version="1.0"?>
<robot name="stick_00">
  <link name="stick_00">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01789"/>
      <inertia ixx="8.487e-07" ixy="0" ixz="0" iyy="2.189e-05" iyz="0" izz="2.189e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_00.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.83 0.26 0.69 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_00.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
