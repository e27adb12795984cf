# The vlaskills node as a colcon / ament package (the repository root is three levels up).
#
# - vlaskills (the Python package) into lib/pythonX.Y/site-packages, lib/vlaskills/vlaskills_node
#   (what `ros2 run vlaskills vlaskills_node` starts: `vlaskills ros`), bin/vlaskills (the CLI),
#   config/ into share/vlaskills/config and the .msg text (rosbags reads it) into
#   share/vlaskills/interfaces; launch/, where the repository has one, into share/vlaskills/launch.
# - vision_msgs and tf2_msgs: decided at every configure. Where one is found (a workspace copy,
#   built before this package because package.xml depends on it, or an underlay such as
#   /opt/ros/jazzy or a venv), that one is used and nothing of the bundled copy is built or
#   installed. Where none is, the bundled interfaces/<pkg> is built and installed into this
#   package's prefix. The bundled packages carry a COLCON_IGNORE, so colcon never sees two
#   packages of one name. -DCMAKE_DISABLE_FIND_PACKAGE_vision_msgs=ON forces the bundled copy.
cmake_minimum_required(VERSION 3.16)
project(vlaskills)

find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)

get_filename_component(VLASKILLS_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../../.." ABSOLUTE)
if(NOT EXISTS "${VLASKILLS_ROOT}/vlaskills/__init__.py")
  message(FATAL_ERROR "vlaskills: the repository root ${VLASKILLS_ROOT} has no vlaskills/")
endif()

include(ExternalProject)
# a copy this package installed on an earlier build is not "provided": decide again
set(CMAKE_FIND_USE_INSTALL_PREFIX OFF)
foreach(msg_pkg vision_msgs tf2_msgs)
  unset(${msg_pkg}_DIR CACHE)
  find_package(${msg_pkg} QUIET)
  if(${msg_pkg}_FOUND)
    message(STATUS "vlaskills: ${msg_pkg} provided by ${${msg_pkg}_DIR}; bundled copy not built")
  else()
    message(STATUS "vlaskills: no ${msg_pkg} found; building the bundled interfaces/${msg_pkg}")
    set(forwarded "")
    foreach(var CMAKE_PREFIX_PATH CMAKE_BUILD_TYPE)
      if(DEFINED ${var} AND NOT "${${var}}" STREQUAL "")
        string(REPLACE ";" "|" value "${${var}}")
        list(APPEND forwarded "-D${var}=${value}")
      endif()
    endforeach()
    ExternalProject_Add(bundled_${msg_pkg}
      SOURCE_DIR "${VLASKILLS_ROOT}/interfaces/${msg_pkg}"
      BINARY_DIR "${CMAKE_CURRENT_BINARY_DIR}/bundled/${msg_pkg}"
      LIST_SEPARATOR "|"
      CMAKE_ARGS
        -Wno-dev
        "-DCMAKE_INSTALL_PREFIX=${CMAKE_INSTALL_PREFIX}"
        "-DPython3_EXECUTABLE=${Python3_EXECUTABLE}"
        "-DPYTHON_EXECUTABLE=${Python3_EXECUTABLE}"
        -DBUILD_TESTING=OFF
        ${forwarded}
      BUILD_ALWAYS ON
    )
  endif()
endforeach()

ament_python_install_package(vlaskills PACKAGE_DIR "${VLASKILLS_ROOT}/vlaskills")

# launchers with this build's interpreter (the one that has the Python dependencies)
foreach(launcher vlaskills_node vlaskills)
  configure_file(launchers/${launcher}.in "${CMAKE_CURRENT_BINARY_DIR}/launchers/${launcher}" @ONLY)
endforeach()
install(PROGRAMS "${CMAKE_CURRENT_BINARY_DIR}/launchers/vlaskills_node"
  "${CMAKE_CURRENT_BINARY_DIR}/launchers/vlaskills" DESTINATION lib/${PROJECT_NAME})
install(PROGRAMS "${CMAKE_CURRENT_BINARY_DIR}/launchers/vlaskills" DESTINATION bin)

install(DIRECTORY "${VLASKILLS_ROOT}/config/" DESTINATION share/${PROJECT_NAME}/config)
install(DIRECTORY "${VLASKILLS_ROOT}/interfaces/" DESTINATION share/${PROJECT_NAME}/interfaces
  FILES_MATCHING PATTERN "*.msg" PATTERN "*.action")
if(IS_DIRECTORY "${VLASKILLS_ROOT}/launch")  # `ros2 launch vlaskills <file>` finds them here
  install(DIRECTORY "${VLASKILLS_ROOT}/launch/" DESTINATION share/${PROJECT_NAME}/launch)
endif()

ament_package()
