<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>watschel_core</name>
  <version>0.1.0</version>
  <description>Watschel's shared base: the geometry and servo calibration files and their loader, the checked number reader, the share-directory finder, the keyframe-sequence contract, the topic/joint/pose names, and the ROS helpers (QoS, message conversion, node main loop).</description>
  <maintainer email="dev@watschel.invalid">Watschel developers</maintainer>
  <license>MIT</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <!-- PyPI: rosbags (watschel_core.bag, rosbag2 MCAP recording; requirements.txt) -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
