<?xml version="1.0"?>
<!-- planar3.xml as a URDF: the same links, joints, damping, limits and torque limits (effort),
     without the armature (URDF has no rotor inertia). The tip is the link "tip", fixed at the end
     of link 3. The numbers and where they come from: planar3.xml. -->
<robot name="planar3">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.0018" iyy="0.08423333333333333" izz="0.08423333333333333" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.00135" iyy="0.040675" izz="0.040675" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.15 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0009" iyy="0.01545" izz="0.01545" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="tip"/>
  <joint name="q1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.9" upper="2.9" effort="100" velocity="3"/>
    <dynamics damping="0.5"/>
  </joint>
  <joint name="q2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.9" upper="2.9" effort="60" velocity="3"/>
    <dynamics damping="0.3"/>
  </joint>
  <joint name="q3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.4 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.9" upper="2.9" effort="30" velocity="3"/>
    <dynamics damping="0.1"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="link3"/>
    <child link="tip"/>
    <origin xyz="0.3 0 0"/>
  </joint>
</robot>
