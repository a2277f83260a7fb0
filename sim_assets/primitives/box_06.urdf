<?xml version="1.0"?>
<robot name="box_06">
  <link name="box_06">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.07346"/>
      <inertia ixx="4.641e-05" ixy="0" ixz="0" iyy="3.702e-05" iyz="0" izz="2.843e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_06.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.45 0.60 0.43 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_06.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
