# The Python module `wmscene` (python/): pybind11 from Debian (pybind11-dev) and an interpreter
# that imports numpy (python3-numpy). WMSCENE_PYTHON: AUTO (default: built when pybind11 and
# such an interpreter are found), ON (required: a missing one stops CMake naming the package)
# or OFF. Sets WMSCENE_BUILD_PYTHON and PYTHON_EXECUTABLE.
set(WMSCENE_PYTHON AUTO CACHE STRING "Build the Python module wmscene: AUTO (when pybind11 is found), ON or OFF")
set(WMSCENE_BUILD_PYTHON OFF)
if(WMSCENE_SANITIZE AND NOT WMSCENE_PYTHON STREQUAL "ON")
  # An instrumented module cannot be imported by an uninstrumented python3 (the sanitizer
  # runtime must come first), so the sanitizer build has no Python module and no python_test.
  message(STATUS "wmscene: no Python module in a sanitizer build (WMSCENE_SANITIZE)")
elseif(NOT WMSCENE_PYTHON STREQUAL "OFF")
  # The first python3 on PATH that has numpy; else Debian's own (python3-numpy installs into it:
  # a python3 from pyenv or a virtual environment earlier on PATH may lack numpy).
  if(NOT PYTHON_EXECUTABLE)
    find_program(WMSCENE_PYTHON3_ON_PATH python3)
    foreach(candidate ${WMSCENE_PYTHON3_ON_PATH} /usr/bin/python3)
      execute_process(COMMAND ${candidate} -c "import numpy" RESULT_VARIABLE numpy_rc OUTPUT_QUIET ERROR_QUIET)
      if(numpy_rc EQUAL 0)
        set(PYTHON_EXECUTABLE ${candidate} CACHE FILEPATH "The Python interpreter of the wmscene module and its tests")
        break()
      endif()
    endforeach()
  endif()
  if(PYTHON_EXECUTABLE)
    find_package(pybind11 CONFIG QUIET)
  endif()
  if(PYTHON_EXECUTABLE AND pybind11_FOUND)
    set(WMSCENE_BUILD_PYTHON ON)
  elseif(WMSCENE_PYTHON STREQUAL "ON")
    wmscene_require(PYTHON_EXECUTABLE python3-numpy "a python3 that imports numpy (WMSCENE_PYTHON=ON)")
    wmscene_require(pybind11_FOUND "pybind11-dev python3-dev" "pybind11 (WMSCENE_PYTHON=ON)")
  else()
    message(STATUS "wmscene: no Python module (install pybind11-dev, python3-dev and python3-numpy: scripts/install-deps)")
  endif()
endif()
