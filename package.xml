<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dmv_sched</name>
  <version>0.1.0</version>
  <description>
    Learning-based measurement scheduling for loosely-coupled cooperative localization:
    DMV cooperative-localization agents that choose which teammates to measure with a small
    ONNX surrogate fed by one scalar of metadata per teammate, a rosbag2 player for the UTIAS
    MRCLAM datasets, an evaluator, and an offline engine comparing schedulers.
  </description>
  <maintainer email="dmv-sched@example.org">dmv_sched developers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>dmv_sched_interfaces</depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- onnxruntime and rosbags have no rosdep keys on every platform:
       install them with pip (requirements/runtime.txt). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
