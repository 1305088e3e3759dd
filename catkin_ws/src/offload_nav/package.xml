<?xml version="1.0"?>
<package format="3">
  <name>offload_nav</name>
  <version>0.1.0</version>
  <description>
    Learned offloading of laser-scan mapping from a resource-limited robot to a cloud SLAM server:
    a pybullet Jackal simulator, MRPT grid SLAM on robot and cloud, an emulated wireless link,
    a move_base-compatible navigator and DQN/Double DQN/PPO offloading policies.
  </description>
  <maintainer email="offload_nav@example.com">offload_nav developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <buildtool_depend condition="$ROS_PYTHON_VERSION == 3">python3-setuptools</buildtool_depend>

  <build_depend>libmrpt-dev</build_depend>
  <build_depend>message_generation</build_depend>
  <build_depend>pybind11-dev</build_depend>
  <build_export_depend>message_runtime</build_export_depend>
  <exec_depend>message_runtime</exec_depend>

  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>std_msgs</depend>

  <!-- used at run time only (no message of ours depends on them) -->
  <exec_depend>actionlib</exec_depend>
  <exec_depend>actionlib_msgs</exec_depend>
  <exec_depend>interactive_markers</exec_depend>
  <exec_depend>move_base_msgs</exec_depend>
  <exec_depend>python3-defusedxml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rosbag</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>rviz</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <!-- pybullet, torch (pinned) and gymnasium come from PyPI into the venv: see requirements.txt -->

  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
