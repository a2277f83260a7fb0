<?xml version="1.0"?>
<robot name="stick_07">
  <link name="stick_07">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01360"/>
      <inertia ixx="4.903e-07" ixy="0" ixz="0" iyy="1.656e-05" iyz="0" izz="1.656e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_07.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.83 0.44 0.37 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_07.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
