cmake_minimum_required(VERSION 3.10)
project(offload_nav)

find_package(catkin REQUIRED COMPONENTS
  geometry_msgs message_generation nav_msgs sensor_msgs std_msgs)

catkin_python_setup()

add_message_files(FILES Collision.msg LinkState.msg MapFeatures.msg OffloadDecision.msg OperatorCommand.msg
  ScanPlan.msg SlamStatus.msg)
add_service_files(FILES ResetLink.srv ResetSim.srv SetOperator.srv)
generate_messages(DEPENDENCIES geometry_msgs nav_msgs sensor_msgs std_msgs)

catkin_package(CATKIN_DEPENDS geometry_msgs message_runtime nav_msgs sensor_msgs std_msgs)

# C++ parts: the MRPT SLAM core, the planner's Dijkstra, the DWA's trajectory scoring and the lidar's
# ray caster, exposed to Python with pybind11 (offload_nav._slam_core, _planner_core, _nav_core, _sim_core).
include_directories(${catkin_INCLUDE_DIRS})
include(cpp/python_modules.cmake)

# Nodes and command-line tools: thin executables over the ROS-free core in src/offload_nav. Listed, not
# globbed, so catkin_lint sees them (test_package_files checks the list against scripts/).
catkin_install_python(PROGRAMS
  scripts/cloud_link
  scripts/demo_drive
  scripts/evaluate
  scripts/grid_slam
  scripts/jackal_sim
  scripts/log2bag
  scripts/map_fusion
  scripts/mission
  scripts/navigator
  scripts/offload_agent
  scripts/operator
  scripts/operator_marker
  scripts/rviz_view
  scripts/scan_clipper
  scripts/slam_log
  scripts/sweep
  scripts/train
  scripts/worldgen
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

install(DIRECTORY config data launch models rviz urdf worlds
  DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  file(GLOB OFFLOAD_NAV_ROSTESTS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} test/graph/*.test)
  foreach(t ${OFFLOAD_NAV_ROSTESTS})
    add_rostest(${t})
  endforeach()
endif()
