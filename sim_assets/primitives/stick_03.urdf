<?xml version="1.0"?>
<robot name="stick_03">
  <link name="stick_03">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02417"/>
      <inertia ixx="1.549e-06" ixy="0" ixz="0" iyy="2.978e-05" iyz="0" izz="2.978e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_03.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.59 0.36 0.59 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_03.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
