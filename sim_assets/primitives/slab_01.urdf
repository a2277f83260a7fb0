<?xml version="1.0"?>
<robot name="slab_01">
  <link name="slab_01">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01549"/>
      <inertia ixx="1.809e-06" ixy="0" ixz="0" iyy="8.359e-06" iyz="0" izz="9.864e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_01.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.20 0.72 0.80 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_01.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
