cmake_minimum_required(VERSION 3.10)
project(offload_nav)

find_package(catkin REQUIRED COMPONENTS
  message_generation std_msgs geometry_msgs sensor_msgs nav_msgs)

catkin_python_setup()

add_message_files(FILES Collision.msg LinkState.msg MapFeatures.msg OffloadDecision.msg)
add_service_files(FILES ResetSim.srv)
generate_messages(DEPENDENCIES std_msgs geometry_msgs sensor_msgs nav_msgs)

catkin_package(CATKIN_DEPENDS message_runtime std_msgs geometry_msgs sensor_msgs nav_msgs)

# C++ parts: the MRPT SLAM core exposed to Python with pybind11 (offload_nav._slam_core).
add_subdirectory(cpp)

# Nodes and command-line tools: thin executables over the ROS-free core in src/offload_nav.
file(GLOB OFFLOAD_NAV_SCRIPTS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} scripts/*)
catkin_install_python(PROGRAMS ${OFFLOAD_NAV_SCRIPTS}
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

install(DIRECTORY launch config worlds urdf rviz
  DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  file(GLOB OFFLOAD_NAV_ROSTESTS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} test/graph/*.test)
  foreach(t ${OFFLOAD_NAV_ROSTESTS})
    add_rostest(${t})
  endforeach()
endif()
