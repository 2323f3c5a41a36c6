<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>watschel_sim</name>
  <version>0.1.0</version>
  <description>Watschel's digital twin: the URDF generated from the one geometry source, the MuJoCo model (mimic joints, servo model, 10-face line feet), a headless Twin library, offscreen rendering and twin_node (plays keyframe_sequence, publishes joint_states, clock, gcom, base pose).</description>
  <maintainer email="dev@watschel.invalid">Watschel developers</maintainer>
  <license>MIT</license>

  <exec_depend>watschel_core</exec_depend>
  <exec_depend>watschel_ik</exec_depend>
  <exec_depend>watschel_keyframes</exec_depend>
  <exec_depend>watschel_lip</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-ruamel.yaml</exec_depend>
  <!-- PyPI: mujoco==4.0.1, numpy-stl, imageio, imageio-ffmpeg, ray==2.60.0 (requirements.txt) -->

  <test_depend>python3-pytest</test_depend>
  <!-- PyPI: yourdfpy==0.0.60 -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
