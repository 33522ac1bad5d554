<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cospeech_ros_training</name>
  <version>0.1.0</version>
  <description>Training and evaluation of cospeech_ros's models: the conditional GAN in PyTorch with the simplified unrolled GAN (Algorithm 2), the authors' checkpoint, corpus preparation from BVH motion capture, the synthetic co-speech benchmark, the paper's evaluation (KDE log-likelihood, velocity histograms, the effect of noise, f0 and intensity) and model selection. Not needed on a robot.</description>
  <maintainer email="cospeech-ros@users.noreply.github.com">cospeech_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cospeech_ros</exec_depend>
  <exec_depend>cospeech_ros_sim</exec_depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-sklearn</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-safetensors-pip</exec_depend>
  <exec_depend>python3-praat-parselmouth-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
