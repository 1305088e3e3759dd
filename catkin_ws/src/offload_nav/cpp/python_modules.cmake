# The pybind11 modules (offload_nav._slam_core, _planner_core, _nav_core, _sim_core): included by the package's
# CMakeLists (catkin build: devel and install space) and by cpp/CMakeLists.txt (standalone build).
# An include, not add_subdirectory: catkin packages hold no CMake subprojects (catkin_lint).
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

# --- Python: the Debian interpreter's ABI (python3.11 on Debian 12). catkin passes PYTHON_EXECUTABLE
# (the project's venv, which runs the Debian interpreter); standalone we pick /usr/bin/python3 rather
# than whatever python3 is first on PATH (pyenv & co. would give a module for another interpreter).
if(PYTHON_EXECUTABLE)
  execute_process(COMMAND ${PYTHON_EXECUTABLE} -c "import sys; print(sys.base_prefix)"
                  OUTPUT_VARIABLE _slam_py_base OUTPUT_STRIP_TRAILING_WHITESPACE)
  if(NOT _slam_py_base STREQUAL "/usr")
    message(WARNING "_slam_core: PYTHON_EXECUTABLE=${PYTHON_EXECUTABLE} is not the Debian "
                    "interpreter (base prefix '${_slam_py_base}'); the module may not import under /usr/bin/python3")
  endif()
endif()

# catkin of ROS 1.17+ (Debian 13) finds the interpreter with CMake's FindPython, and pybind11 then takes
# the headers from that search too: ask it for them (Debian 12's catkin uses FindPythonInterp, and
# pybind11 its own search).
if(Python_FOUND AND NOT TARGET Python::Module)
  find_package(Python COMPONENTS Interpreter Development.Module)
  if(NOT TARGET Python::Module)
    message(FATAL_ERROR "_slam_core: the Python headers of ${Python_EXECUTABLE} were not found: install "
                        "the Debian package 'python3-dev':  sudo apt-get install python3-dev")
  endif()
endif()
find_package(pybind11 2.6 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(FATAL_ERROR "_slam_core: pybind11 (CMake config) not found: install the Debian package "
                      "'pybind11-dev' (and 'python3-dev'):  sudo apt-get install pybind11-dev python3-dev")
endif()

# --- MRPT 2.x, one CMake config per library (Debian: libmrpt-slam-dev pulls maps, obs, poses, ...).
set(_slam_mrpt_libs graphslam graphs slam maps obs poses bayes config random system)
foreach(_lib ${_slam_mrpt_libs})
  find_package(mrpt-${_lib} CONFIG QUIET)
  if(NOT mrpt-${_lib}_FOUND)
    message(FATAL_ERROR "_slam_core: MRPT library mrpt-${_lib} (CMake config) not found: install the "
                        "Debian packages 'libmrpt-slam-dev' and 'libmrpt-graphslam-dev' (MRPT >= 2.5):  sudo apt-get install libmrpt-slam-dev libmrpt-graphslam-dev")
  endif()
  list(APPEND _slam_mrpt_targets mrpt::${_lib})
endforeach()
message(STATUS "_slam_core: MRPT ${mrpt-slam_VERSION}, pybind11 ${pybind11_VERSION}, "
               "Python ${PYTHON_EXECUTABLE}")

set(_slam_dir ${CMAKE_CURRENT_LIST_DIR})
add_library(_slam_core MODULE ${_slam_dir}/bindings.cpp ${_slam_dir}/correlative.cpp
            ${_slam_dir}/graph_slam.cpp ${_slam_dir}/grid_export.cpp ${_slam_dir}/kd_tree.cpp
            ${_slam_dir}/keyframe.cpp ${_slam_dir}/particle_slam.cpp ${_slam_dir}/pl_icp.cpp
            ${_slam_dir}/scan_geometry.cpp ${_slam_dir}/slam_core.cpp)
target_link_libraries(_slam_core PRIVATE pybind11::module ${_slam_mrpt_targets})
# -O2 on purpose (after the build type's flags, so it wins): MRPT itself is built -O2 by Debian and -O3
# buys nothing measurable here; warnings on for our file only.
target_compile_options(_slam_core PRIVATE -O2 -Wall -Wextra)

add_library(_planner_core MODULE ${_slam_dir}/planner_core.cpp)
target_link_libraries(_planner_core PRIVATE pybind11::module)
target_compile_options(_planner_core PRIVATE -O2 -Wall -Wextra)

# the local planner's trajectory scoring and the planar lidar's ray caster (no MRPT either)
add_library(_nav_core MODULE ${_slam_dir}/nav_core.cpp)
target_link_libraries(_nav_core PRIVATE pybind11::module)
target_compile_options(_nav_core PRIVATE -O2 -Wall -Wextra)
add_library(_sim_core MODULE ${_slam_dir}/ray_caster.cpp)
target_link_libraries(_sim_core PRIVATE pybind11::module)
target_compile_options(_sim_core PRIVATE -O2 -Wall -Wextra)

# what pybind11_add_module does, spelled out so linters see the targets: the extension's name
# (no lib prefix, the interpreter's suffix) and hidden symbols
# and where the module goes: the devel space (then install) under catkin, the build folder standalone
foreach(_module _slam_core _planner_core _nav_core _sim_core)
  pybind11_extension(${_module})
  set_target_properties(${_module} PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  if(DEFINED CATKIN_DEVEL_PREFIX AND DEFINED CATKIN_PACKAGE_PYTHON_DESTINATION)
    set_target_properties(${_module} PROPERTIES
      LIBRARY_OUTPUT_DIRECTORY ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_PYTHON_DESTINATION})
    install(TARGETS ${_module} LIBRARY DESTINATION ${CATKIN_PACKAGE_PYTHON_DESTINATION})
  else()
    set_target_properties(${_module} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
  endif()
endforeach()
