<?xml version="1.0"?>
<robot name="stick_09">
  <link name="stick_09">
    <contact>
      <lateral_friction value="1.0"/>
      <rolling_friction value="0.001"/>
      <spinning_friction value="0.001"/>
    </contact>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="0.00742"/>
      <inertia ixx="1.835e-07" ixy="0" ixz="0" iyy="5.740e-06" iyz="0" izz="5.740e-06"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_09.obj" scale="1 1 1"/></geometry>
      <material name="m"><color rgba="0.33 0.88 0.28 1"/></material>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry><mesh filename="stick_09.obj" scale="1 1 1"/></geometry>
    </collision>
  </link>
</robot>
