<?xml version="1.0"?>
<robot name="ell_03">
  <link name="ell_03">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.05965"/>
      <inertia ixx="7.858e-05" ixy="0" ixz="0" iyy="7.858e-05" iyz="0" izz="1.513e-04"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_03.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.33 0.72 0.26 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_03.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
