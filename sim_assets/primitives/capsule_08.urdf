<?xml version="1.0"?>
<robot name="capsule_08">
  <link name="capsule_08">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.01058"/>
      <inertia ixx="2.385e-06" ixy="0" ixz="0" iyy="2.385e-06" iyz="0" izz="7.053e-07"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_08.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.26 0.66 0.39 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_08.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
