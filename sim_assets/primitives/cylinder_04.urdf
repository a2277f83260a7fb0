<?xml version="1.0"?>
<robot name="cylinder_04">
  <link name="cylinder_04">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.05923"/>
      <inertia ixx="2.504e-05" ixy="0" ixz="0" iyy="2.504e-05" iyz="0" izz="2.036e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_04.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.57 0.75 0.49 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="cylinder_04.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
