<?xml version="1.0"?>
<robot name="ell_08">
  <link name="ell_08">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.04075"/>
      <inertia ixx="4.402e-05" ixy="0" ixz="0" iyy="1.750e-05" iyz="0" izz="5.761e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_08.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.49 0.63 0.69 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_08.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
