# Shared test helpers (temporary folders, paths of ../shared and models/, subprocess runner).
add_library(dpface_testing STATIC testing.cc)
target_include_directories(dpface_testing PUBLIC "${CMAKE_SOURCE_DIR}")
target_link_libraries(dpface_testing PUBLIC dpface_util GTest::gtest)
target_compile_definitions(dpface_testing PRIVATE
  DPFACE_SHARED_DIR="${DPFACE_SHARED_DIR}" DPFACE_MODELS_DIR="${DPFACE_MODELS_DIR}"
  DPFACE_BINARY_DIR="${CMAKE_BINARY_DIR}" DPFACE_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# Fixtures that need a project library, one test library per folder (linked by that folder's tests
# and the command-line tests; header-only fixtures in testing/ need none).
add_library(dpface_flame_testing STATIC testing/synthetic_cloud.cc)
target_link_libraries(dpface_flame_testing PUBLIC dpface_flame)
add_library(dpface_mvs_bridge_testing STATIC testing/patch_match_synthetic.cc)
target_link_libraries(dpface_mvs_bridge_testing PUBLIC dpface_mvs_bridge)

# Integration and command-line tests: they run the built `dpface` binary as a subprocess.
file(GLOB cli_tests CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc")
if(cli_tests)
  add_executable(dpface_cli_test ${cli_tests})
  target_link_libraries(dpface_cli_test PRIVATE dpface_colmap_exe dpface_testing dpface_flame_testing
    dpface_mvs_bridge_testing GTest::gtest_main)
  add_dependencies(dpface_cli_test dpface)
  gtest_discover_tests(dpface_cli_test DISCOVERY_TIMEOUT 60)
endif()
