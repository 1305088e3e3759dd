# offload_nav._slam_core: the MRPT grid-SLAM core as a pybind11 extension module, and
# offload_nav._planner_core: the global planner's Dijkstra (no MRPT).
#
# Built two ways:
#   * from the package CMakeLists (add_subdirectory(cpp) after catkin_package()): the module goes to the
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
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

# --- Python: the Debian interpreter's ABI (python3.11 on Debian 12). catkin passes PYTHON_EXECUTABLE
# (the project's venv, which runs the Debian interpreter); standalone we pick /usr/bin/python3 rather
# than whatever python3 is first on PATH (pyenv & co. would give a module for another interpreter).
if(NOT PYTHON_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python interpreter the module is built for")
endif()
if(PYTHON_EXECUTABLE)
  execute_process(COMMAND ${PYTHON_EXECUTABLE} -c "import sys; print(sys.base_prefix)"
                  OUTPUT_VARIABLE _slam_py_base OUTPUT_STRIP_TRAILING_WHITESPACE)
  if(NOT _slam_py_base STREQUAL "/usr")
    message(WARNING "offload_nav._slam_core: PYTHON_EXECUTABLE=${PYTHON_EXECUTABLE} is not the Debian "
                    "interpreter (base prefix '${_slam_py_base}'); the module may not import under /usr/bin/python3")
  endif()
endif()

find_package(pybind11 2.6 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(FATAL_ERROR "offload_nav: pybind11 (CMake config) not found: install the Debian package "
                      "'pybind11-dev' (and 'python3-dev'):  sudo apt-get install pybind11-dev python3-dev")
endif()

# --- MRPT 2.x, one CMake config per library (Debian: libmrpt-slam-dev pulls maps, obs, poses, ...).
set(_slam_mrpt_libs graphslam graphs slam maps obs poses bayes config random system)
foreach(_lib ${_slam_mrpt_libs})
  find_package(mrpt-${_lib} CONFIG QUIET)
  if(NOT mrpt-${_lib}_FOUND)
    message(FATAL_ERROR "offload_nav: MRPT library mrpt-${_lib} (CMake config) not found: install the "
                        "Debian packages 'libmrpt-slam-dev' and 'libmrpt-graphslam-dev' (MRPT >= 2.5):  sudo apt-get install libmrpt-slam-dev libmrpt-graphslam-dev")
  endif()
  list(APPEND _slam_mrpt_targets mrpt::${_lib})
endforeach()
message(STATUS "offload_nav._slam_core: MRPT ${mrpt-slam_VERSION}, pybind11 ${pybind11_VERSION}, "
               "Python ${PYTHON_EXECUTABLE}")

pybind11_add_module(_slam_core MODULE bindings.cpp slam_core.cpp corridor_match.cpp grid_export.cpp graph_slam.cpp
                    pl_icp.cpp correlative.cpp)
target_link_libraries(_slam_core PRIVATE ${_slam_mrpt_targets})
# -O2 on purpose (after the build type's flags, so it wins): MRPT itself is built -O2 by Debian and -O3
# buys nothing measurable here; warnings on for our file only.
target_compile_options(_slam_core PRIVATE -O2 -Wall -Wextra)

pybind11_add_module(_planner_core MODULE planner_core.cpp)
target_compile_options(_planner_core PRIVATE -O2 -Wall -Wextra)

foreach(_module _slam_core _planner_core)
  if(DEFINED CATKIN_DEVEL_PREFIX AND DEFINED CATKIN_PACKAGE_PYTHON_DESTINATION)
    set_target_properties(${_module} PROPERTIES
      LIBRARY_OUTPUT_DIRECTORY ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_PYTHON_DESTINATION})
    install(TARGETS ${_module} LIBRARY DESTINATION ${CATKIN_PACKAGE_PYTHON_DESTINATION})
  else()
    set_target_properties(${_module} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
  endif()
endforeach()
