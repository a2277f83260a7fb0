<?xml version="1.0"?>
<robot name="capsule_03">
  <link name="capsule_03">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02339"/>
      <inertia ixx="1.018e-05" ixy="0" ixz="0" iyy="1.018e-05" iyz="0" izz="2.452e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_03.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.36 0.29 0.40 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_03.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
