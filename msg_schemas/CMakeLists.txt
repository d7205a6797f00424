# bistable_sim_msgs: the ROS 2 interface package of bistable_sim, built against the ROS 2 wheels
# from PyPI (pip install ./msg_schemas, scikit-build-core) or by colcon.
# 3.21: the IMPORTED_TARGETS directory property used below.
cmake_minimum_required(VERSION 3.21)
project(bistable_sim_msgs C CXX)

# The same interpreter as rosidl_generator_py picks (unversioned name first, first on PATH),
# unless scikit-build-core or the user hands one over through Python3_EXECUTABLE.
set(Python3_FIND_UNVERSIONED_NAMES FIRST)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)

# The ROS wheels install their CMake packages under <prefix>/share, next to the
# <prefix>/lib/pythonX.Y/site-packages they come with. pip runs the build with the venv's bin
# off PATH (and, when isolated, with the build requirements in a prefix of their own), so
# CMake's default search misses them: add the prefix of every site-packages on sys.path.
execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c [=[
import os, sys
tail = os.path.join("lib", f"python{sys.version_info[0]}.{sys.version_info[1]}", "site-packages")
prefixes = []
for entry in sys.path:
    entry = os.path.normpath(entry)
    if entry.endswith(os.sep + tail):
        prefix = entry[: -len(tail) - 1]
        if os.path.isdir(os.path.join(prefix, "share")) and prefix not in prefixes:
            prefixes.append(prefix)
print(";".join(prefixes), end="")
]=]
  OUTPUT_VARIABLE _bistable_sim_msgs_python_prefixes
  COMMAND_ERROR_IS_FATAL ANY
)
list(APPEND CMAKE_PREFIX_PATH ${_bistable_sim_msgs_python_prefixes})
# The type supports are found through the ament resource index (AMENT_PREFIX_PATH), which
# `pip install` leaves unset; append the same prefixes (configure time only).
set(_ament_prefix_path "$ENV{AMENT_PREFIX_PATH}")
foreach(_prefix IN LISTS _bistable_sim_msgs_python_prefixes)
  if(_ament_prefix_path STREQUAL "")
    set(_ament_prefix_path "${_prefix}")
  else()
    string(APPEND _ament_prefix_path ":${_prefix}")
  endif()
endforeach()
set(ENV{AMENT_PREFIX_PATH} "${_ament_prefix_path}")
message(STATUS "bistable_sim_msgs: Python ${Python3_EXECUTABLE}, ROS prefixes ${_bistable_sim_msgs_python_prefixes}")

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/SliderState.msg"
  "msg/StickSlipEvent.msg"
  "msg/RunParameters.msg"
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()

# The CMake exports of the PyPI ROS wheels carry the include directories of the manylinux image
# that built them (its Python and NumPy headers). CMake refuses to generate with a non-existent
# include directory on an imported target, so drop those here and give the
# *__rosidl_generator_py targets this interpreter's headers instead. This only touches this
# build's view of the imported targets, never the installed files or the machine.

function(bistable_sim_msgs_repair_imported_includes)
  get_directory_property(_targets IMPORTED_TARGETS)
  foreach(_target IN LISTS _targets)
    get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs)
      set(_dirs "")
    endif()
    set(_kept "")
    foreach(_dir IN LISTS _dirs)
      # Generator expressions are evaluated later; keep them as they are.
      if(_dir MATCHES "^\\$<" OR EXISTS "${_dir}")
        list(APPEND _kept "${_dir}")
      endif()
    endforeach()
    if(_target MATCHES "__rosidl_generator_py$")
      list(APPEND _kept ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
      list(REMOVE_DUPLICATES _kept)
    endif()
    if(NOT "${_kept}" STREQUAL "${_dirs}")
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
    endif()
  endforeach()
endfunction()

bistable_sim_msgs_repair_imported_includes()
