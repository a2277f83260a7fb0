<?xml version="1.0"?>
<robot name="ell_06">
  <link name="ell_06">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.06818"/>
      <inertia ixx="8.898e-05" ixy="0" ixz="0" iyy="8.898e-05" iyz="0" izz="1.705e-04"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_06.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.74 0.82 0.64 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_06.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
