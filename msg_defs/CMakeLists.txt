cmake_minimum_required(VERSION 3.8)
project(cdpr_workspace_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(action_msgs REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/IKSolution.msg"
  "msg/Border.msg"
  "msg/Polyline.msg"
  "msg/Margins.msg"
  "msg/PathViolation.msg"
  "msg/Reachability.msg"
  "msg/FKSolution.msg"
  "srv/SolveIK.srv"
  "srv/CheckPose.srv"
  "srv/ComputeCrossSection.srv"
  "srv/SolveFK.srv"
  "srv/CheckPath.srv"
  "action/ComputeCrossSection.action"
  "action/ComputeAtlas.action"
  DEPENDENCIES geometry_msgs nav_msgs std_msgs action_msgs
)

# The ros-jazzy-* wheels export *__rosidl_generator_py targets whose include
# directories point at the machine the wheels were built on
# (/opt/python/...).  Replace those by this interpreter's own directories, or
# cmake's generate step fails with "includes non-existent path".
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(NOT _dirs)
    continue()
  endif()
  set(_fixed "")
  set(_changed FALSE)
  foreach(_dir IN LISTS _dirs)
    if(NOT _dir MATCHES "\\$<" AND NOT EXISTS "${_dir}")
      set(_changed TRUE)
    else()
      list(APPEND _fixed "${_dir}")
    endif()
  endforeach()
  if(_changed)
    list(APPEND _fixed ${Python3_INCLUDE_DIRS} ${Python3_NumPy_INCLUDE_DIRS})
    list(REMOVE_DUPLICATES _fixed)
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_fixed}")
  endif()
endforeach()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
