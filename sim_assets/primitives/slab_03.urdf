<?xml version="1.0"?>
<robot name="slab_03">
  <link name="slab_03">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.03084"/>
      <inertia ixx="5.452e-06" ixy="0" ixz="0" iyy="3.735e-05" iyz="0" izz="4.212e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_03.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.73 0.84 0.53 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_03.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
