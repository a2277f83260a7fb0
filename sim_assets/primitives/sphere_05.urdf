<?xml version="1.0"?>
<robot name="sphere_05">
  <link name="sphere_05">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.04737"/>
      <inertia ixx="1.516e-05" ixy="0" ixz="0" iyy="1.516e-05" iyz="0" izz="1.516e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="sphere_05.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.37 0.30 0.67 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="sphere_05.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
