<?xml version="1.0"?>
<robot name="box_08">
  <link name="box_08">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.03762"/>
      <inertia ixx="2.035e-05" ixy="0" ixz="0" iyy="1.315e-05" iyz="0" izz="1.062e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_08.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.37 0.81 0.24 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="box_08.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
