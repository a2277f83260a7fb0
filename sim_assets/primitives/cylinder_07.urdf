<?xml version="1.0"?>
<robot name="cylinder_07">
  <link name="cylinder_07">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.05011"/>
      <inertia ixx="1.653e-05" ixy="0" ixz="0" iyy="1.653e-05" iyz="0" izz="2.135e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_07.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.88 0.82 0.78 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_07.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
