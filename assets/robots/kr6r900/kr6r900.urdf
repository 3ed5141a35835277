<?xml version="1.0"?>
<!--
  KUKA KR 6 R900 sixx (KR AGILUS), written for swept from the published kinematics and axis data:
  base-to-A2 height 400 mm, A1-A2 offset 25 mm, A2-A3 455 mm, A3-A4 offset 35 mm, A3-wrist 420 mm,
  wrist-flange 80 mm; A1 +-170, A2 -190/+45, A3 -120/+156, A4 +-185, A5 +-120, A6 +-350 degrees;
  rated axis speeds 360, 300, 360, 381, 388, 615 deg/s.
  Frames: the world is the base frame on the floor, z up, x forward. At q = 0 the arm is stretched
  horizontally along +x (upper arm and forearm in line, as in KUKA's zero position), A2 and A3
  positive move the arm down, A1, A4 and A6 turn about -z, -x and -x as on the real robot.
  The flange frame's z axis is the tool direction (along A6).
  Collision geometry: our own primitives following the arm's silhouette within a few centimetres;
  a capsule is written as a cylinder with two spheres, since URDF has no capsule.
-->
<robot name="kr6r900">
  <link name="base_link">
    <collision name="base_plate"><origin xyz="0 0 0.04"/><geometry><box size="0.26 0.26 0.08"/></geometry></collision>
    <collision name="base_a1_housing"><origin xyz="0 0 0.14"/><geometry><cylinder radius="0.105" length="0.12"/></geometry></collision>
  </link>

  <joint name="joint_a1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 0 -1"/>
    <limit lower="-2.96705972839" upper="2.96705972839" effort="0" velocity="6.28318530718"/>
  </joint>
  <link name="link_1">
    <collision name="column"><origin xyz="0 0 0.08"/><geometry><cylinder radius="0.095" length="0.16"/></geometry></collision>
    <collision name="a2_housing"><origin xyz="0.025 0 0.2" rpy="1.5707963268 0 0"/><geometry><cylinder radius="0.085" length="0.22"/></geometry></collision>
  </link>

  <joint name="joint_a2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0.025 0 0.2" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.31612557879" upper="0.785398163397" effort="0" velocity="5.23598775598"/>
  </joint>
  <link name="link_2">
    <collision name="upper_arm"><origin xyz="0.2275 0 0"/><geometry><box size="0.40 0.10 0.12"/></geometry></collision>
    <collision name="a2_hub"><origin xyz="0 0 0" rpy="1.5707963268 0 0"/><geometry><cylinder radius="0.075" length="0.16"/></geometry></collision>
    <collision name="a3_hub"><origin xyz="0.455 0 0" rpy="1.5707963268 0 0"/><geometry><cylinder radius="0.065" length="0.14"/></geometry></collision>
  </link>

  <joint name="joint_a3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0.455 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.09439510239" upper="2.72271363311" effort="0" velocity="6.28318530718"/>
  </joint>
  <link name="link_3">
    <collision name="a3_housing"><origin xyz="0.03 0 0.03"/><geometry><box size="0.16 0.12 0.13"/></geometry></collision>
  </link>

  <joint name="joint_a4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0.11 0 0.035" rpy="0 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="-3.22885911619" upper="3.22885911619" effort="0" velocity="6.64970444469"/>
  </joint>
  <link name="link_4">
    <collision name="forearm"><origin xyz="0.12 0 0" rpy="0 1.5707963268 0"/><geometry><cylinder radius="0.05" length="0.24"/></geometry></collision>
    <collision name="forearm_cap"><origin xyz="0.0 0 0"/><geometry><sphere radius="0.05"/></geometry></collision>
    <collision name="wrist_fork"><origin xyz="0.28 0 0"/><geometry><box size="0.08 0.11 0.08"/></geometry></collision>
  </link>

  <joint name="joint_a5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0.31 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.09439510239" upper="2.09439510239" effort="0" velocity="6.77187749707"/>
  </joint>
  <link name="link_5">
    <collision name="wrist"><origin xyz="0 0 0" rpy="1.5707963268 0 0"/><geometry><cylinder radius="0.042" length="0.09"/></geometry></collision>
    <collision name="wrist_neck"><origin xyz="0.035 0 0" rpy="0 1.5707963268 0"/><geometry><cylinder radius="0.036" length="0.05"/></geometry></collision>
  </link>

  <joint name="joint_a6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0.07 0 0" rpy="0 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="-6.10865238198" upper="6.10865238198" effort="0" velocity="10.7337748998"/>
  </joint>
  <link name="link_6">
    <collision name="flange_disc"><origin xyz="0.005 0 0" rpy="0 1.5707963268 0"/><geometry><cylinder radius="0.032" length="0.01"/></geometry></collision>
  </link>

  <joint name="joint_flange" type="fixed">
    <parent link="link_6"/><child link="flange"/>
    <origin xyz="0.01 0 0" rpy="0 1.5707963268 0"/>
  </joint>
  <link name="flange"/>
</robot>
