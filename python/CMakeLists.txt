# The `dpface` Python module (pybind11), built into build/python/: PYTHONPATH=build/python.
# It is built for Debian's python3 (/usr/bin/python3, whose python3-numpy setup installs) unless
# Python_EXECUTABLE names another interpreter.
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize")
  # A sanitized extension cannot be loaded into an unsanitized interpreter.
  message(STATUS "dpface: no Python module in a sanitizer build")
  return()
endif()
if(NOT Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(Python COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG)
if(NOT pybind11_FOUND OR NOT Python_FOUND)
  message(STATUS "dpface: no Python module (pybind11-dev and python3-dev are needed)")
  return()
endif()
pybind11_add_module(dpface_python dpface_module.cc)
set_target_properties(dpface_python PROPERTIES OUTPUT_NAME dpface
  LIBRARY_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/python")
target_link_libraries(dpface_python PRIVATE dpface_colmap_controllers)
if(DPFACE_BUILD_TESTS)
  add_test(NAME PythonModule.ReconstructsLikeTheCli
    COMMAND "${Python_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/test_dpface.py"
            "$<TARGET_FILE:dpface>" "${DPFACE_MODELS_DIR}")
  set_tests_properties(PythonModule.ReconstructsLikeTheCli PROPERTIES
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;QT_QPA_PLATFORM=offscreen" TIMEOUT 600)
endif()
