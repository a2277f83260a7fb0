<?xml version="1.0"?>
<robot name="capsule_02">
  <link name="capsule_02">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02272"/>
      <inertia ixx="7.382e-06" ixy="0" ixz="0" iyy="7.382e-06" iyz="0" izz="2.760e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_02.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.88 0.59 0.38 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_02.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
