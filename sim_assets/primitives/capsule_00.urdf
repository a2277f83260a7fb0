<?xml version="1.0"?>
<robot name="capsule_00">
  <link name="capsule_00">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.02889"/>
      <inertia ixx="8.501e-06" ixy="0" ixz="0" iyy="8.501e-06" iyz="0" izz="4.979e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_00.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.70 0.21 0.73 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_00.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
