<?xml version="1.0"?>
<robot name="ell_04">
  <link name="ell_04">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02883"/>
      <inertia ixx="3.513e-05" ixy="0" ixz="0" iyy="1.074e-05" iyz="0" izz="4.423e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_04.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.27 0.20 0.43 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_04.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
