# Lets CMake build interface packages against the ros-jazzy-* wheels: their exported CMake targets name the include
# directories of the interpreter and numpy the wheels were built with (/opt/python/cp311-cp311/...), which do not
# exist elsewhere, and CMake refuses an imported target whose include directory is missing. Passed as
# -DCMAKE_PROJECT_INCLUDE=THIS_FILE, it replaces those two directories on every imported target with the ones of
# the Python that builds (Python3_EXECUTABLE, else python3 on PATH), at the end of the configure step, before CMake
# checks them. Nothing installed is modified, so it survives a reinstall of the wheels.
function(_ros_wheels_use_this_python)
  if(NOT Python3_EXECUTABLE)
    find_program(Python3_EXECUTABLE NAMES python3 REQUIRED)
  endif()
  execute_process(
    COMMAND "${Python3_EXECUTABLE}" -c
      "import sysconfig, numpy; print(sysconfig.get_paths()['include'] + ';' + numpy.get_include(), end='')"
    OUTPUT_VARIABLE _dirs
    RESULT_VARIABLE _status)
  if(NOT _status EQUAL 0)
    message(FATAL_ERROR "${Python3_EXECUTABLE} could not name its include directories and numpy's")
  endif()
  list(GET _dirs 0 _python_include)
  list(GET _dirs 1 _numpy_include)
  get_directory_property(_targets DIRECTORY "${CMAKE_SOURCE_DIR}" IMPORTED_TARGETS)
  foreach(_target IN LISTS _targets)
    get_target_property(_includes ${_target} INTERFACE_INCLUDE_DIRECTORIES)
    if(_includes MATCHES "/opt/python/cp311-cp311/")
      list(TRANSFORM _includes REPLACE "^/opt/python/cp311-cp311/include/python3\\.11$" "${_python_include}")
      list(TRANSFORM _includes REPLACE "^/opt/python/cp311-cp311/lib/python3\\.11/site-packages/numpy/_core/include$"
        "${_numpy_include}")
      set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_includes}")
    endif()
  endforeach()
endfunction()
cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL _ros_wheels_use_this_python)
