<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>watschel_servo_bridge</name>
  <version>0.1.0</version>
  <description>Sends the whole timed keyframe sequence over a framed serial protocol (docs/protocol.md) to the ATmega328P firmware, which interpolates the servo pulses on its own clock; servo_bridge_node subscribes keyframe_sequence and publishes /diagnostics; watschel-bridge is the command line.</description>
  <maintainer email="dev@watschel.invalid">Watschel developers</maintainer>
  <license>MIT</license>

  <exec_depend>watschel_core</exec_depend>
  <exec_depend>watschel_keyframes</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-ruamel.yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
