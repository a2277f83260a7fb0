<?xml version="1.0"?>
<robot name="ell_09">
  <link name="ell_09">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.03941"/>
      <inertia ixx="2.970e-05" ixy="0" ixz="0" iyy="3.263e-05" iyz="0" izz="5.892e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_09.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.40 0.36 0.69 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_09.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
