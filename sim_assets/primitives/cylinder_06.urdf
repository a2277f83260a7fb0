<?xml version="1.0"?>
<robot name="cylinder_06">
  <link name="cylinder_06">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.10176"/>
      <inertia ixx="7.314e-05" ixy="0" ixz="0" iyy="7.314e-05" iyz="0" izz="4.205e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_06.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.21 0.80 0.89 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_06.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
