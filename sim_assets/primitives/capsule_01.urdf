<?xml version="1.0"?>
<robot name="capsule_01">
  <link name="capsule_01">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.03868"/>
      <inertia ixx="2.076e-05" ixy="0" ixz="0" iyy="2.076e-05" iyz="0" izz="6.109e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_01.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.25 0.79 0.25 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_01.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
