<?xml version="1.0"?>
<robot name="ell_02">
  <link name="ell_02">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.05563"/>
      <inertia ixx="5.485e-05" ixy="0" ixz="0" iyy="4.821e-05" iyz="0" izz="9.652e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_02.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.78 0.68 0.79 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_02.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
