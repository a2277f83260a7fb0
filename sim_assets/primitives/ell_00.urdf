<?xml version="1.0"?>
<robot name="ell_00">
  <link name="ell_00">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02830"/>
      <inertia ixx="2.837e-05" ixy="0" ixz="0" iyy="1.190e-05" iyz="0" izz="3.862e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_00.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.65 0.71 0.26 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_00.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
