<?xml version="1.0"?>
<!-- Franka Emika Panda for the ROMAN lab, written for this project from the maker's published
     kinematics (modified Denavit-Hartenberg, Craig's convention):
       a     = 0, 0, 0, 0.0825, -0.0825, 0, 0.088          (m)
       d     = 0.333, 0, 0.316, 0, 0.384, 0, 0              (m), flange d = 0.107
       alpha = 0, -pi/2, pi/2, pi/2, -pi/2, pi/2, pi/2
     A joint i origin is Rot_x(alpha_{i-1}) Trans_x(a_{i-1}) Trans_z(d_i), i.e. in URDF terms
     rpy = (alpha_{i-1}, 0, 0) and xyz = (a_{i-1}, -sin(alpha_{i-1}) d_i, cos(alpha_{i-1}) d_i).
     Joint position and velocity limits and the rated torques are the datasheet's; link masses
     are the published identified values (about 18 kg for the arm). Collision shapes are
     primitives (cylinders for the links, boxes for the hand and fingers). Inertias are those of
     the primitives, about the link frame's axes (rpy 0 inertial frames are required). -->
<robot name="panda">
  <link name="panda_link0">
    <inertial><origin xyz="-0.04 0 0.06"/><mass value="2.92"/>
      <inertia ixx="0.010" iyy="0.010" izz="0.010" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.09"/><geometry><cylinder radius="0.08" length="0.18"/></geometry></collision>
  </link>
  <joint name="panda_joint1" type="revolute">
    <origin xyz="0 0 0.333" rpy="0 0 0"/><parent link="panda_link0"/><child link="panda_link1"/>
    <axis xyz="0 0 1"/><limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87"/>
  </joint>
  <link name="panda_link1">
    <inertial><origin xyz="0 -0.03 -0.07"/><mass value="4.970684"/>
      <inertia ixx="0.0703" iyy="0.0706" izz="0.0091" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.08"/><geometry><cylinder radius="0.06" length="0.14"/></geometry></collision>
  </link>
  <joint name="panda_joint2" type="revolute">
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/><parent link="panda_link1"/><child link="panda_link2"/>
    <axis xyz="0 0 1"/><limit lower="-1.7628" upper="1.7628" velocity="2.175" effort="87"/>
  </joint>
  <link name="panda_link2">
    <inertial><origin xyz="0 -0.07 0.03"/><mass value="0.646926"/>
      <inertia ixx="0.0080" iyy="0.0028" izz="0.0080" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 -0.12 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.055" length="0.2"/></geometry></collision>
  </link>
  <joint name="panda_joint3" type="revolute">
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/><parent link="panda_link2"/><child link="panda_link3"/>
    <axis xyz="0 0 1"/><limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87"/>
  </joint>
  <link name="panda_link3">
    <inertial><origin xyz="0.044 0.025 -0.038"/><mass value="3.228604"/>
      <inertia ixx="0.0372" iyy="0.0361" izz="0.0108" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.04 0 -0.05"/><geometry><cylinder radius="0.055" length="0.1"/></geometry></collision>
  </link>
  <joint name="panda_joint4" type="revolute">
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/><parent link="panda_link3"/><child link="panda_link4"/>
    <axis xyz="0 0 1"/><limit lower="-3.0718" upper="-0.0698" velocity="2.175" effort="87"/>
  </joint>
  <link name="panda_link4">
    <inertial><origin xyz="-0.039 0.102 0.026"/><mass value="3.587895"/>
      <inertia ixx="0.0259" iyy="0.0196" izz="0.0283" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="-0.06 0.16 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.05" length="0.2"/></geometry></collision>
  </link>
  <joint name="panda_joint5" type="revolute">
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/><parent link="panda_link4"/><child link="panda_link5"/>
    <axis xyz="0 0 1"/><limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12"/>
  </joint>
  <link name="panda_link5">
    <inertial><origin xyz="0 0.038 -0.109"/><mass value="1.225946"/>
      <inertia ixx="0.0356" iyy="0.0294" izz="0.0087" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0.03 -0.1"/><geometry><cylinder radius="0.045" length="0.14"/></geometry></collision>
  </link>
  <joint name="panda_joint6" type="revolute">
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><parent link="panda_link5"/><child link="panda_link6"/>
    <axis xyz="0 0 1"/><limit lower="-0.0175" upper="3.7525" velocity="2.61" effort="12"/>
  </joint>
  <link name="panda_link6">
    <inertial><origin xyz="0.051 0.009 0.011"/><mass value="1.666555"/>
      <inertia ixx="0.0020" iyy="0.0040" izz="0.0054" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0.06 0 0"/><geometry><cylinder radius="0.045" length="0.08"/></geometry></collision>
  </link>
  <joint name="panda_joint7" type="revolute">
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/><parent link="panda_link6"/><child link="panda_link7"/>
    <axis xyz="0 0 1"/><limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12"/>
  </joint>
  <link name="panda_link7">
    <inertial><origin xyz="0 0 0.079"/><mass value="0.735522"/>
      <inertia ixx="0.0125" iyy="0.0100" izz="0.0048" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.055"/><geometry><cylinder radius="0.04" length="0.05"/></geometry></collision>
  </link>
  <!-- The hand on the flange (d = 0.107), turned -45 degrees about the flange axis as mounted. -->
  <joint name="panda_hand_joint" type="fixed">
    <origin xyz="0 0 0.107" rpy="0 0 -0.7853981633974483"/><parent link="panda_link7"/><child link="panda_hand"/>
  </joint>
  <link name="panda_hand">
    <inertial><origin xyz="0 0 0.03"/><mass value="0.73"/>
      <inertia ixx="0.0025" iyy="0.0003" izz="0.0026" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.03"/><geometry><box size="0.05 0.2 0.05"/></geometry></collision>
  </link>
  <!-- Fingers: prismatic, 0 (closed) to 0.04 m each; pads 5 cm long, inner face at the joint. -->
  <joint name="panda_finger_joint1" type="prismatic">
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><parent link="panda_hand"/><child link="panda_leftfinger"/>
    <axis xyz="0 1 0"/><limit lower="0.0" upper="0.04" velocity="0.2" effort="70"/>
  </joint>
  <link name="panda_leftfinger">
    <inertial><origin xyz="0 0.008 0.025"/><mass value="0.015"/>
      <inertia ixx="2.3e-6" iyy="2.3e-6" izz="7.5e-7" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0.008 0.025"/><geometry><box size="0.02 0.016 0.05"/></geometry></collision>
  </link>
  <joint name="panda_finger_joint2" type="prismatic">
    <origin xyz="0 0 0.0584" rpy="0 0 0"/><parent link="panda_hand"/><child link="panda_rightfinger"/>
    <axis xyz="0 -1 0"/><limit lower="0.0" upper="0.04" velocity="0.2" effort="70"/>
  </joint>
  <link name="panda_rightfinger">
    <inertial><origin xyz="0 -0.008 0.025"/><mass value="0.015"/>
      <inertia ixx="2.3e-6" iyy="2.3e-6" izz="7.5e-7" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 -0.008 0.025"/><geometry><box size="0.02 0.016 0.05"/></geometry></collision>
  </link>
</robot>
