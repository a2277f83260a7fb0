<?xml version="1.0"?>
<robot name="box_05">
  <link name="box_05">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02627"/>
      <inertia ixx="4.882e-06" ixy="0" ixz="0" iyy="7.061e-06" iyz="0" izz="7.714e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_05.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.71 0.57 0.42 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_05.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
