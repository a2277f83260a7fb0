<?xml version="1.0"?>
<robot name="slab_08">
  <link name="slab_08">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02480"/>
      <inertia ixx="4.349e-06" ixy="0" ixz="0" iyy="2.993e-05" iyz="0" izz="3.393e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_08.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.47 0.73 0.51 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_08.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
