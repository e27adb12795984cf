# vlaskills_bundled_interface(<pkg>): use the workspace's or an underlay's <pkg> where CMake
# finds one; build the bundled ${VLASKILLS_ROOT}/interfaces/<pkg> into this package's prefix
# only where none is found.
#
# A bundled copy records what it installed in share/vlaskills/bundled/<pkg>.files. In an
# isolated install (colcon's default: the prefix is <install>/vlaskills, only this package's
# files) that copy is left out of the search, and once another <pkg> appears (a workspace
# copy, or `rosdep install` of the robot's) it is removed at install time, so it never
# shadows the robot's. In a merged or plain install the prefix is shared: a <pkg> found
# there counts as provided unless it is the recorded bundled copy, and nothing is removed.
include(ExternalProject)

function(vlaskills_bundled_interface msg_pkg)
  set(prefix "${CMAKE_INSTALL_PREFIX}")
  get_filename_component(own_prefix "${prefix}" REALPATH)
  get_filename_component(prefix_name "${prefix}" NAME)
  set(record "${prefix}/share/${PROJECT_NAME}/bundled/${msg_pkg}.files")
  set(isolated OFF)
  if(prefix_name STREQUAL PROJECT_NAME)
    set(isolated ON)
    # CMake >= 3.23 skips these prefixes; an older one may find the copy and rebuild it
    list(APPEND CMAKE_IGNORE_PREFIX_PATH "${prefix}" "${own_prefix}")
  endif()

  unset(${msg_pkg}_DIR CACHE)
  find_package(${msg_pkg} QUIET)
  set(provided OFF)
  if(${msg_pkg}_FOUND)
    get_filename_component(found_dir "${${msg_pkg}_DIR}" REALPATH)
    string(FIND "${found_dir}/" "${own_prefix}/" at)
    if(NOT at EQUAL 0 OR (NOT isolated AND NOT EXISTS "${record}"))
      set(provided ON)
    endif()
  endif()

  if(provided)
    message(STATUS "vlaskills: ${msg_pkg} provided by ${${msg_pkg}_DIR}; bundled copy not built")
    if(EXISTS "${record}" AND isolated)
      message(STATUS "vlaskills: the bundled ${msg_pkg} of an earlier build is removed at install")
      install(CODE "
        file(STRINGS \"${record}\" files)
        set(dirs \"\")
        foreach(file IN LISTS files)
          string(FIND \"\${file}\" \"${prefix}/\" at)
          if(at EQUAL 0)
            file(REMOVE \"\${file}\")
            get_filename_component(dir \"\${file}\" DIRECTORY)
            get_filename_component(ext \"\${file}\" LAST_EXT)
            if(ext STREQUAL \".py\")  # what importing the modules compiled
              file(REMOVE_RECURSE \"\${dir}/__pycache__\")
            endif()
            list(APPEND dirs \"\${dir}\")
          endif()
        endforeach()
        file(REMOVE \"${record}\")
        get_filename_component(dir \"${record}\" DIRECTORY)
        list(APPEND dirs \"\${dir}\")
        # then the folders left without files (empty subfolders included), upwards
        foreach(pass RANGE 8)
          if(NOT dirs)
            break()
          endif()
          list(REMOVE_DUPLICATES dirs)
          set(parents \"\")
          foreach(dir IN LISTS dirs)
            file(GLOB_RECURSE left LIST_DIRECTORIES false \"\${dir}/*\")
            if(NOT left AND NOT dir STREQUAL \"${prefix}\" AND IS_DIRECTORY \"\${dir}\")
              file(REMOVE_RECURSE \"\${dir}\")
              get_filename_component(parent \"\${dir}\" DIRECTORY)
              list(APPEND parents \"\${parent}\")
            endif()
          endforeach()
          set(dirs \${parents})
        endforeach()
      ")
    elseif(EXISTS "${record}")
      message(WARNING "vlaskills: a bundled ${msg_pkg} from an earlier build is still in ${prefix} "
        "(listed in ${record}); remove those files so that it does not shadow ${${msg_pkg}_DIR}")
    endif()
    return()
  endif()

  message(STATUS "vlaskills: no ${msg_pkg} found; building the bundled interfaces/${msg_pkg}")
  set(forwarded "")
  foreach(var CMAKE_PREFIX_PATH CMAKE_BUILD_TYPE)
    if(DEFINED ${var} AND NOT "${${var}}" STREQUAL "")
      string(REPLACE ";" "|" value "${${var}}")
      list(APPEND forwarded "-D${var}=${value}")
    endif()
  endforeach()
  set(binary_dir "${CMAKE_CURRENT_BINARY_DIR}/bundled/${msg_pkg}")
  # configured, built and installed into this package's prefix during this package's build
  ExternalProject_Add(bundled_${msg_pkg}
    SOURCE_DIR "${VLASKILLS_ROOT}/interfaces/${msg_pkg}"
    BINARY_DIR "${binary_dir}"
    LIST_SEPARATOR "|"
    CMAKE_ARGS
      -Wno-dev
      "-DCMAKE_INSTALL_PREFIX=${prefix}"
      "-DPython3_EXECUTABLE=${Python3_EXECUTABLE}"
      "-DPYTHON_EXECUTABLE=${Python3_EXECUTABLE}"
      -DBUILD_TESTING=OFF
      ${forwarded}
    BUILD_ALWAYS ON
  )
  install(FILES "${binary_dir}/install_manifest.txt"
    DESTINATION share/${PROJECT_NAME}/bundled RENAME ${msg_pkg}.files)
endfunction()
