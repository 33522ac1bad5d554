<?xml version="1.0"?>
<!-- The head and arm chain (links and joints) of ros-naoqi/nao_robot nao_description/urdf/naoV50_generated_urdf/nao.urdf
     at commit 67476469a1371b00b17538eb6ea336367ece7d44, licence BSD-3-Clause (nao_description package.xml: BSD).
     The cylinder visuals are ours (approximate sizes; the original draws meshes), for the demo videos,
     the live view and bags. test_urdf_kinematics.py checks retarget/robots/nao.yaml against it. -->
<robot name="NaoH25V50">
  <link name="Neck" />
  <link name="Head">
    <visual>
      <origin xyz="0 0 0.055" rpy="0 0 0" />
      <geometry><cylinder radius="0.045" length="0.11" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
  </link>
  <link name="torso">
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0" />
      <geometry><cylinder radius="0.05" length="0.17" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
    <visual>
      <origin xyz="0 0 0.1" rpy="1.5708 0 0" />
      <geometry><cylinder radius="0.025" length="0.196" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
  </link>
  <link name="LShoulder" />
  <link name="LBicep">
    <visual>
      <origin xyz="0.0525 0.0075 0" rpy="0 1.5708 0" />
      <geometry><cylinder radius="0.022" length="0.105" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
  </link>
  <link name="LElbow" />
  <link name="LForeArm">
    <visual>
      <origin xyz="0.057 0 0" rpy="0 1.5708 0" />
      <geometry><cylinder radius="0.018" length="0.114" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
  </link>
  <link name="l_wrist" />
  <link name="RShoulder" />
  <link name="RBicep">
    <visual>
      <origin xyz="0.0525 -0.0075 0" rpy="0 1.5708 0" />
      <geometry><cylinder radius="0.022" length="0.105" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
  </link>
  <link name="RElbow" />
  <link name="RForeArm">
    <visual>
      <origin xyz="0.057 0 0" rpy="0 1.5708 0" />
      <geometry><cylinder radius="0.018" length="0.114" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
  </link>
  <link name="r_wrist" />
  <joint name="HeadYaw" type="revolute">
    <parent link="torso" />
    <child link="Neck" />
    <origin rpy="0 0 0" xyz="0 0 0.1265" />
    <axis xyz="0 0 1.0" />
    <limit effort="1.547" lower="-2.08567" upper="2.08567" velocity="8.26797" />
  </joint>
  <joint name="HeadPitch" type="revolute">
    <parent link="Neck" />
    <child link="Head" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="0 1.0 0" />
    <limit effort="1.532" lower="-0.671952" upper="0.514872" velocity="7.19407" />
  </joint>
  <joint name="LShoulderPitch" type="revolute">
    <parent link="torso" />
    <child link="LShoulder" />
    <origin rpy="0 0 0" xyz="0 0.098 0.1" />
    <axis xyz="0 1.0 0" />
    <limit effort="1.329" lower="-2.08567" upper="2.08567" velocity="8.26797" />
  </joint>
  <joint name="LShoulderRoll" type="revolute">
    <parent link="LShoulder" />
    <child link="LBicep" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit effort="1.7835" lower="-0.314159" upper="1.32645" velocity="7.19407" />
  </joint>
  <joint name="LElbowYaw" type="revolute">
    <parent link="LBicep" />
    <child link="LElbow" />
    <origin rpy="0 0 0" xyz="0.105 0.015 0" />
    <axis xyz="1.0 0 0" />
    <limit effort="1.547" lower="-2.08567" upper="2.08567" velocity="8.26797" />
  </joint>
  <joint name="LElbowRoll" type="revolute">
    <parent link="LElbow" />
    <child link="LForeArm" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit effort="1.532" lower="-1.54462" upper="-0.0349066" velocity="7.19407" />
  </joint>
  <joint name="LWristYaw" type="revolute">
    <parent link="LForeArm" />
    <child link="l_wrist" />
    <origin rpy="0 0 0" xyz="0.05595 0 0" />
    <axis xyz="1.0 0 0" />
    <limit effort="0.4075" lower="-1.82387" upper="1.82387" velocity="24.6229" />
  </joint>
  <joint name="RShoulderPitch" type="revolute">
    <parent link="torso" />
    <child link="RShoulder" />
    <origin rpy="0 0 0" xyz="0 -0.098 0.1" />
    <axis xyz="0 1.0 0" />
    <limit effort="1.329" lower="-2.08567" upper="2.08567" velocity="8.26797" />
  </joint>
  <joint name="RShoulderRoll" type="revolute">
    <parent link="RShoulder" />
    <child link="RBicep" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit effort="1.783" lower="-1.32645" upper="0.314159" velocity="7.19407" />
  </joint>
  <joint name="RElbowYaw" type="revolute">
    <parent link="RBicep" />
    <child link="RElbow" />
    <origin rpy="0 0 0" xyz="0.105 -0.015 0" />
    <axis xyz="1.0 0 0" />
    <limit effort="1.547" lower="-2.08567" upper="2.08567" velocity="8.26797" />
  </joint>
  <joint name="RElbowRoll" type="revolute">
    <parent link="RElbow" />
    <child link="RForeArm" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit effort="1.532" lower="0.0349066" upper="1.54462" velocity="7.19407" />
  </joint>
  <joint name="RWristYaw" type="revolute">
    <parent link="RForeArm" />
    <child link="r_wrist" />
    <origin rpy="0 0 0" xyz="0.05595 0 0" />
    <axis xyz="1.0 0 0" />
    <limit effort="0.4075" lower="-1.82387" upper="1.82387" velocity="24.6229" />
  </joint>
</robot>
