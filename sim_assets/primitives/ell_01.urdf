<?xml version="1.0"?>
<robot name="ell_01">
  <link name="ell_01">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02052"/>
      <inertia ixx="5.667e-06" ixy="0" ixz="0" iyy="1.218e-05" iyz="0" izz="1.665e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_01.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.34 0.86 0.31 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="ell_01.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
