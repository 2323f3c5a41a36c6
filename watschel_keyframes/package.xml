<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>watschel_keyframes</name>
  <version>0.1.0</version>
  <description>Watschel's keyframe-sequence contract (trajectory_msgs/JointTrajectory on keyframe_sequence), gait files with timing profiles, and the keyframe_publisher node.</description>
  <maintainer email="dev@watschel.invalid">Watschel developers</maintainer>
  <license>MIT</license>

  <exec_depend>watschel_core</exec_depend>
  <exec_depend>watschel_ik</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-ruamel.yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
