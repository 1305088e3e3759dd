# offload_nav._slam_core: the MRPT grid-SLAM core as a pybind11 extension module, and
# offload_nav._planner_core: the global planner's Dijkstra, offload_nav._nav_core: the DWA's trajectory
# scoring, and offload_nav._sim_core: the planar lidar's ray caster (these three without MRPT).
#
# The build itself is python_modules.cmake, used two ways:
#   * from the package CMakeLists (include(cpp/python_modules.cmake) after catkin_package()): the module goes to the
#     devel space as ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_PYTHON_DESTINATION}/_slam_core*.so, where
#     catkin's generated offload_nav/__init__.py makes it importable as offload_nav._slam_core, and is
#     installed to ${CATKIN_PACKAGE_PYTHON_DESTINATION};
#   * standalone, for development:
#       cmake -S catkin_ws/src/offload_nav/cpp -B /tmp/slambuild -DCMAKE_BUILD_TYPE=Release
#       cmake --build /tmp/slambuild -j2
#     then the module is in /tmp/slambuild (put it on PYTHONPATH as offload_nav/_slam_core*.so, or
#     next to the sources, to import it).
cmake_minimum_required(VERSION 3.10)
project(offload_nav_slam_core CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# the Debian interpreter's ABI, not whatever python3 is first on PATH (pyenv & co.)
if(NOT PYTHON_EXECUTABLE AND EXISTS "/usr/bin/python3")
  set(PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python interpreter the module is built for")
endif()

include(${CMAKE_CURRENT_SOURCE_DIR}/python_modules.cmake)
