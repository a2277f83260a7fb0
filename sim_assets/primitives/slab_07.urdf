<?xml version="1.0"?>
<robot name="slab_07">
  <link name="slab_07">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01366"/>
      <inertia ixx="9.212e-07" ixy="0" ixz="0" iyy="9.042e-06" iyz="0" izz="9.636e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_07.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.78 0.57 0.77 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_07.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
