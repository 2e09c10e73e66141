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
  <!-- The maintainer is the project's committer identity (git config user.name/user.email). -->
  <maintainer email="maintainers@users.noreply.dmvsched.example">Dmvsched maintainers</maintainer>
  <!-- The code: Apache-2.0 (LICENSE). The embedded UTIAS MRCLAM Dataset 6
       (dmv_sched/data/) is the authors' data, redistributed unchanged for research use
       with its citation (Leung et al., IJRR 30(8), 2011); its terms are in
       dmv_sched/data/README.md and are not covered by this licence. -->
  <license file="LICENSE">Apache-2.0</license>

  <!-- Run time: every third-party import of dmv_sched/ and launch/ has its key here
       (test/package/test_package_dependencies.py derives them from the code). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <!-- path and markers for rviz2 / Foxglove (dmv_sched/ros/viz.py) -->
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>dmv_sched_interfaces</exec_depend>
  <!-- launch/team.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-ruamel.yaml</exec_depend>
  <!-- onnxruntime and rosbags are on PyPI only: rosdep installs them with pip. -->
  <exec_depend>python3-onnxruntime-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- The optional `train` extra (scikit-learn, skl2onnx, onnx, matplotlib) is not a run
       dependency: pip install -r requirements/dev.txt. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>
  <test_depend>python3-sklearn</test_depend>
  <test_depend>python3-matplotlib</test_depend>
  <!-- the tests drive the nodes with the real command-line tools -->
  <test_depend>ros2run</test_depend>
  <test_depend>ros2launch</test_depend>
  <test_depend>ros2param</test_depend>
  <test_depend>ros2topic</test_depend>
  <!-- pip only (requirements/dev.txt): onnx, skl2onnx, pytest-timeout,
       pytest-rerunfailures, ruff, evo (its evo_ape CLI checks our TUM files; no rosdep
       key is known for it, so it is not a test_depend here) -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
