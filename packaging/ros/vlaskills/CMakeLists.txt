# The vlaskills node as a colcon / ament package (the repository root is three levels up).
#
# - vlaskills (the Python package) into lib/pythonX.Y/site-packages, lib/vlaskills/vlaskills_node
#   (what `ros2 run vlaskills vlaskills_node` starts: `vlaskills ros`), bin/vlaskills (the CLI),
#   config/ into share/vlaskills/config and the .msg text (rosbags reads it) into
#   share/vlaskills/interfaces; the example launch file (examples/launch) into share/vlaskills/launch.
# - vision_msgs and tf2_msgs: decided at every configure. Where one is found (a workspace copy,
#   built before this package because package.xml depends on it, or an underlay such as
#   /opt/ros/jazzy or a venv), that one is used and nothing of the bundled copy is built or
#   installed. Where none is, the bundled interfaces/<pkg> is built and installed into this
#   package's prefix (cmake/bundled_interfaces.cmake, which also removes that copy once
#   another appears). The bundled packages carry a COLCON_IGNORE, so colcon never sees two
#   packages of one name. -DCMAKE_DISABLE_FIND_PACKAGE_vision_msgs=ON forces the bundled copy.
cmake_minimum_required(VERSION 3.16)
project(vlaskills)

find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)

get_filename_component(VLASKILLS_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../../.." ABSOLUTE)
if(NOT EXISTS "${VLASKILLS_ROOT}/vlaskills/__init__.py")
  message(FATAL_ERROR "vlaskills: the repository root ${VLASKILLS_ROOT} has no vlaskills/")
endif()

include(cmake/bundled_interfaces.cmake)
vlaskills_bundled_interface(vision_msgs)
vlaskills_bundled_interface(tf2_msgs)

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
if(IS_DIRECTORY "${VLASKILLS_ROOT}/examples/launch")  # `ros2 launch vlaskills vlaskills.launch.py`
  install(DIRECTORY "${VLASKILLS_ROOT}/examples/launch/" DESTINATION share/${PROJECT_NAME}/launch
    PATTERN "__pycache__" EXCLUDE)
endif()

ament_package()
