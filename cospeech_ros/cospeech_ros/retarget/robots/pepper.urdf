<?xml version="1.0"?>
<!-- The head and arm chain (links and joints) of ros-naoqi/pepper_robot pepper_description/urdf/pepper1.0_generated_urdf/pepper.urdf
     at commit 60d4e08d9d46e7ac1f86b85dff6e0009d043fd1c, licence Apache-2.0 (pepper_description package.xml).
     The cylinder visuals are ours (approximate sizes; the original draws meshes), for the demo videos,
     the live view and bags. test_urdf_kinematics.py checks retarget/robots/pepper.yaml against it. -->
<robot name="JulietteY20MP">
  <link name="Neck" />
  <link name="Head">
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0" />
      <geometry><cylinder radius="0.09" length="0.2" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
  </link>
  <link name="torso">
    <visual>
      <origin xyz="-0.03 0 -0.08" rpy="0 0 0" />
      <geometry><cylinder radius="0.09" length="0.3" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
    <visual>
      <origin xyz="-0.057 0 0.08682" rpy="1.5708 0 0" />
      <geometry><cylinder radius="0.04" length="0.3" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
  </link>
  <link name="LShoulder" />
  <link name="LBicep">
    <visual>
      <origin xyz="0.0906 0.0075 0" rpy="0 1.5708 0" />
      <geometry><cylinder radius="0.035" length="0.1812" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
  </link>
  <link name="LElbow" />
  <link name="LForeArm">
    <visual>
      <origin xyz="0.11 0 0" rpy="0 1.5708 0" />
      <geometry><cylinder radius="0.03" length="0.22" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
  </link>
  <link name="l_wrist" />
  <link name="RShoulder" />
  <link name="RBicep">
    <visual>
      <origin xyz="0.0906 -0.0075 0" rpy="0 1.5708 0" />
      <geometry><cylinder radius="0.035" length="0.1812" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
  </link>
  <link name="RElbow" />
  <link name="RForeArm">
    <visual>
      <origin xyz="0.11 0 0" rpy="0 1.5708 0" />
      <geometry><cylinder radius="0.03" length="0.22" /></geometry>
      <material name="grey"><color rgba="0.7 0.7 0.75 1" /></material>
    </visual>
  </link>
  <link name="r_wrist" />
  <joint name="HeadYaw" type="revolute">
    <parent link="torso" />
    <child link="Neck" />
    <origin rpy="0 0 0" xyz="-0.038 0 0.1699" />
    <axis xyz="0 0 1.0" />
    <limit effort="5.428" lower="-2.08567" upper="2.08567" velocity="7.33998" />
  </joint>
  <joint name="HeadPitch" type="revolute">
    <parent link="Neck" />
    <child link="Head" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="0 1.0 0" />
    <limit effort="2.666" lower="-0.706858" upper="0.637045" velocity="9.22756" />
  </joint>
  <joint name="LShoulderPitch" type="revolute">
    <parent link="torso" />
    <child link="LShoulder" />
    <origin rpy="0 0 0" xyz="-0.057 0.14974 0.08682" />
    <axis xyz="0 1.0 0" />
    <limit effort="5.428" lower="-2.08567" upper="2.08567" velocity="7.33998" />
  </joint>
  <joint name="LShoulderRoll" type="revolute">
    <parent link="LShoulder" />
    <child link="LBicep" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit effort="2.666" lower="0.00872665" upper="1.56207" velocity="9.22756" />
  </joint>
  <joint name="LElbowYaw" type="revolute">
    <parent link="LBicep" />
    <child link="LElbow" />
    <origin rpy="0 -0.157079 0" xyz="0.1812 0.015 0.00013" />
    <axis xyz="1.0 0 0" />
    <limit effort="5.428" lower="-2.08567" upper="2.08567" velocity="7.33998" />
  </joint>
  <joint name="LElbowRoll" type="revolute">
    <parent link="LElbow" />
    <child link="LForeArm" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit effort="2.666" lower="-1.56207" upper="-0.00872665" velocity="9.22756" />
  </joint>
  <joint name="LWristYaw" type="revolute">
    <parent link="LForeArm" />
    <child link="l_wrist" />
    <origin rpy="0 0 0" xyz="0.15 0 0" />
    <axis xyz="1.0 0 0" />
    <limit effort="0.2014" lower="-1.82387" upper="1.82387" velocity="17.3835" />
  </joint>
  <joint name="RShoulderPitch" type="revolute">
    <parent link="torso" />
    <child link="RShoulder" />
    <origin rpy="0 0 0" xyz="-0.057 -0.14974 0.08682" />
    <axis xyz="0 1.0 0" />
    <limit effort="5.428" lower="-2.08567" upper="2.08567" velocity="7.33998" />
  </joint>
  <joint name="RShoulderRoll" type="revolute">
    <parent link="RShoulder" />
    <child link="RBicep" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit effort="2.666" lower="-1.56207" upper="-0.00872665" velocity="9.22756" />
  </joint>
  <joint name="RElbowYaw" type="revolute">
    <parent link="RBicep" />
    <child link="RElbow" />
    <origin rpy="0 -0.157079 0" xyz="0.1812 -0.015 0.00013" />
    <axis xyz="1.0 0 0" />
    <limit effort="5.428" lower="-2.08567" upper="2.08567" velocity="7.33998" />
  </joint>
  <joint name="RElbowRoll" type="revolute">
    <parent link="RElbow" />
    <child link="RForeArm" />
    <origin rpy="0 0 0" xyz="0 0 0" />
    <axis xyz="0 0 1.0" />
    <limit effort="2.666" lower="0.00872665" upper="1.56207" velocity="9.22756" />
  </joint>
  <joint name="RWristYaw" type="revolute">
    <parent link="RForeArm" />
    <child link="r_wrist" />
    <origin rpy="0 0 0" xyz="0.15 0 0" />
    <axis xyz="1.0 0 0" />
    <limit effort="0.2014" lower="-1.82387" upper="1.82387" velocity="17.3835" />
  </joint>
</robot>
