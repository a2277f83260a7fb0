<?xml version="1.0"?>
<robot name="capsule_09">
  <link name="capsule_09">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.05212"/>
      <inertia ixx="3.178e-05" ixy="0" ixz="0" iyy="3.178e-05" iyz="0" izz="1.049e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_09.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.29 0.81 0.24 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_09.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
