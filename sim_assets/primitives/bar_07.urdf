<?xml version="1.0"?>
<robot name="bar_07">
  <link name="bar_07">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.03051"/>
      <inertia ixx="2.899e-06" ixy="0" ixz="0" iyy="3.095e-05" iyz="0" izz="3.133e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_07.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.62 0.66 0.84 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="bar_07.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
