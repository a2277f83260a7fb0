<?xml version="1.0"?>
<robot name="slab_04">
  <link name="slab_04">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02551"/>
      <inertia ixx="4.015e-06" ixy="0" ixz="0" iyy="3.083e-05" iyz="0" izz="3.441e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_04.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.74 0.60 0.27 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_04.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
