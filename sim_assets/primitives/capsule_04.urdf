<?xml version="1.0"?>
<robot name="capsule_04">
  <link name="capsule_04">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.03684"/>
      <inertia ixx="1.596e-05" ixy="0" ixz="0" iyy="1.596e-05" iyz="0" izz="6.324e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_04.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.77 0.59 0.40 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="capsule_04.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
