# The `dpface` command line: the dispatcher and one thin file per command.
dpface_library(NAME colmap_exe DEPS dpface_colmap_controllers dpface_eval)
add_executable(dpface main.cc)
target_link_libraries(dpface PRIVATE dpface_colmap_exe)
set_target_properties(dpface PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}")
# Tests that run the binary.
foreach(test_target dpface_colmap_scene_test dpface_colmap_controllers_test)
  if(TARGET ${test_target})
    add_dependencies(${test_target} dpface)
  endif()
endforeach()
