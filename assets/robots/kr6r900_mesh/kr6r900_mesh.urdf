<?xml version="1.0"?>
<!--
  kr6r900_mesh: the shipped KUKA KR 6 R900 (kr6r900/kr6r900.urdf: same joints, limits and frames)
  with every collision primitive replaced by a closed, edge-rounded, mostly non-convex triangle mesh
  of 1,152-4,608 triangles (binary STL, 36,000 in all), as a CAD export of the same silhouette would give. It is
  the mesh robot that tests and benches use to exercise the mesh paths the way users' robots do;
  meshes/make_meshes.py writes the meshes and README.md says how and why.
-->
<robot name="kr6r900_mesh">
  <link name="base_link">
    <collision name="base_plate"><origin xyz="0 0 0.04"/><geometry><mesh filename="package://kr6r900_mesh/meshes/base_plate.stl"/></geometry></collision>
    <collision name="base_a1_housing"><origin xyz="0 0 0.14"/><geometry><mesh filename="package://kr6r900_mesh/meshes/base_a1_housing.stl"/></geometry></collision>
  </link>

  <joint name="joint_a1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 0 -1"/>
    <limit lower="-2.96705972839" upper="2.96705972839" effort="0" velocity="6.28318530718"/>
  </joint>
  <link name="link_1">
    <collision name="column"><origin xyz="0 0 0.08"/><geometry><mesh filename="package://kr6r900_mesh/meshes/column.stl"/></geometry></collision>
    <collision name="a2_housing"><origin xyz="0.025 0 0.2" rpy="1.5707963268 0 0"/><geometry><mesh filename="package://kr6r900_mesh/meshes/a2_housing.stl"/></geometry></collision>
  </link>

  <joint name="joint_a2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0.025 0 0.2" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.31612557879" upper="0.785398163397" effort="0" velocity="5.23598775598"/>
  </joint>
  <link name="link_2">
    <collision name="upper_arm"><origin xyz="0.2275 0 0"/><geometry><mesh filename="package://kr6r900_mesh/meshes/upper_arm.stl"/></geometry></collision>
    <collision name="a2_hub"><origin xyz="0 0 0" rpy="1.5707963268 0 0"/><geometry><mesh filename="package://kr6r900_mesh/meshes/a2_hub.stl"/></geometry></collision>
    <collision name="a3_hub"><origin xyz="0.455 0 0" rpy="1.5707963268 0 0"/><geometry><mesh filename="package://kr6r900_mesh/meshes/a3_hub.stl"/></geometry></collision>
  </link>

  <joint name="joint_a3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0.455 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.09439510239" upper="2.72271363311" effort="0" velocity="6.28318530718"/>
  </joint>
  <link name="link_3">
    <collision name="a3_housing"><origin xyz="0.03 0 0.03"/><geometry><mesh filename="package://kr6r900_mesh/meshes/a3_housing.stl"/></geometry></collision>
  </link>

  <joint name="joint_a4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0.11 0 0.035" rpy="0 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="-3.22885911619" upper="3.22885911619" effort="0" velocity="6.64970444469"/>
  </joint>
  <link name="link_4">
    <collision name="forearm"><origin xyz="0.12 0 0" rpy="0 1.5707963268 0"/><geometry><mesh filename="package://kr6r900_mesh/meshes/forearm.stl"/></geometry></collision>
    <collision name="forearm_cap"><origin xyz="0.0 0 0"/><geometry><mesh filename="package://kr6r900_mesh/meshes/forearm_cap.stl"/></geometry></collision>
    <collision name="wrist_fork"><origin xyz="0.28 0 0"/><geometry><mesh filename="package://kr6r900_mesh/meshes/wrist_fork.stl"/></geometry></collision>
  </link>

  <joint name="joint_a5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0.31 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.09439510239" upper="2.09439510239" effort="0" velocity="6.77187749707"/>
  </joint>
  <link name="link_5">
    <collision name="wrist"><origin xyz="0 0 0" rpy="1.5707963268 0 0"/><geometry><mesh filename="package://kr6r900_mesh/meshes/wrist.stl"/></geometry></collision>
    <collision name="wrist_neck"><origin xyz="0.035 0 0" rpy="0 1.5707963268 0"/><geometry><mesh filename="package://kr6r900_mesh/meshes/wrist_neck.stl"/></geometry></collision>
  </link>

  <joint name="joint_a6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0.07 0 0" rpy="0 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="-6.10865238198" upper="6.10865238198" effort="0" velocity="10.7337748998"/>
  </joint>
  <link name="link_6">
    <collision name="flange_disc"><origin xyz="0.005 0 0" rpy="0 1.5707963268 0"/><geometry><mesh filename="package://kr6r900_mesh/meshes/flange_disc.stl"/></geometry></collision>
  </link>

  <joint name="joint_flange" type="fixed">
    <parent link="link_6"/><child link="flange"/>
    <origin xyz="0.01 0 0" rpy="0 1.5707963268 0"/>
  </joint>
  <link name="flange"/>
</robot>
