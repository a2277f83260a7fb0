<?xml version="1.0"?>
<robot name="sphere_02">
  <link name="sphere_02">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.04840"/>
      <inertia ixx="1.571e-05" ixy="0" ixz="0" iyy="1.571e-05" iyz="0" izz="1.571e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="sphere_02.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.56 0.44 0.90 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="sphere_02.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
