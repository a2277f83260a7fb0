<?xml version="1.0"?>
<robot name="ell_05">
  <link name="ell_05">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.05135"/>
      <inertia ixx="3.195e-05" ixy="0" ixz="0" iyy="6.973e-05" iyz="0" izz="9.732e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_05.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.61 0.87 0.70 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_05.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
