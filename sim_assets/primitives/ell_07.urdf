<?xml version="1.0"?>
<robot name="ell_07">
  <link name="ell_07">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02592"/>
      <inertia ixx="2.443e-05" ixy="0" ixz="0" iyy="9.773e-06" iyz="0" izz="3.268e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_07.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.32 0.60 0.58 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_07.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
