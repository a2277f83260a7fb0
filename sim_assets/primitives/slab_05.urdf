<?xml version="1.0"?>
<robot name="slab_05">
  <link name="slab_05">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01311"/>
      <inertia ixx="1.318e-06" ixy="0" ixz="0" iyy="5.571e-06" iyz="0" izz="6.609e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_05.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.50 0.50 0.61 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_05.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
