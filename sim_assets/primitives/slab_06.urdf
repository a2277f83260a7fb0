<?xml version="1.0"?>
<robot name="slab_06">
  <link name="slab_06">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01864"/>
      <inertia ixx="1.425e-06" ixy="0" ixz="0" iyy="1.777e-05" iyz="0" izz="1.868e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_06.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.78 0.83 0.61 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="slab_06.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
