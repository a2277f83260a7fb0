<?xml version="1.0"?>
<robot name="slab_00">
  <link name="slab_00">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.03015"/>
      <inertia ixx="4.684e-06" ixy="0" ixz="0" iyy="2.998e-05" iyz="0" izz="3.374e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_00.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.36 0.45 0.49 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_00.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
