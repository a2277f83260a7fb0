<?xml version="1.0"?>
<robot name="capsule_06">
  <link name="capsule_06">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.03558"/>
      <inertia ixx="1.548e-05" ixy="0" ixz="0" iyy="1.548e-05" iyz="0" izz="5.855e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_06.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.79 0.30 0.48 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_06.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
