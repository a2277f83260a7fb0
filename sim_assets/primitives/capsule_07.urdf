<?xml version="1.0"?>
<robot name="capsule_07">
  <link name="capsule_07">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.04586"/>
      <inertia ixx="1.764e-05" ixy="0" ixz="0" iyy="1.764e-05" iyz="0" izz="1.114e-05"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_07.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.78 0.49 0.78 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_07.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
