<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>watschel_bringup</name>
  <version>0.1.0</version>
  <description>Watschel bring-up: the main job (LIP table, keyframe_publisher, twin_node over DDS, report), the node parameter files, and launch files (twin.launch.py, robot.launch.py).</description>
  <maintainer email="dev@watschel.invalid">Watschel developers</maintainer>
  <license>MIT</license>

  <exec_depend>watschel_core</exec_depend>
  <exec_depend>watschel_keyframes</exec_depend>
  <exec_depend>watschel_lip</exec_depend>
  <exec_depend>watschel_sim</exec_depend>
  <exec_depend>watschel_servo_bridge</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
