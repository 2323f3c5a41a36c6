<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>watschel_studio</name>
  <version>0.1.0</version>
  <description>Watschel keyframe studio: IK variable and joint sliders kept consistent both ways, the URDF robot with its gCoM, keyframe editing with undo, a validated round-trip save, kinematic and MuJoCo previews, publishing on keyframe_sequence.</description>
  <maintainer email="dev@watschel.invalid">Watschel developers</maintainer>
  <license>MIT</license>

  <exec_depend>watschel_core</exec_depend>
  <exec_depend>watschel_ik</exec_depend>
  <exec_depend>watschel_keyframes</exec_depend>
  <exec_depend>watschel_sim</exec_depend>
  <exec_depend>watschel_servo_bridge</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- PyPI: viser, yourdfpy (requirements.txt) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
