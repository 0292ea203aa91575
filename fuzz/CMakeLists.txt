# Fuzz targets of the parsers (see fuzz_target.h for the contract).
#
# Every target <name>_fuzzer.cc is built into a replay test, dpface_fuzz_<name>_test (any
# compiler, part of the normal suite): seeds, committed regression inputs (each with the outcome
# it must give in <name>.expected, see replay_test.cc) and a seeded set of mutations.
# With -DDPFACE_FUZZ=ON and clang, each also becomes a libFuzzer binary <name>_fuzzer and a seed
# writer <name>_seeds; scripts/fuzz.sh configures that build (with ASan and UBSan) and runs them.
option(DPFACE_FUZZ "Build the libFuzzer targets (clang only)" OFF)
if(DPFACE_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "DPFACE_FUZZ=ON needs clang (libFuzzer); configure with "
                      "-DCMAKE_CXX_COMPILER=clang++ or use scripts/fuzz.sh")
endif()

add_library(dpface_fuzz_target STATIC fuzz_target.cc)
target_include_directories(dpface_fuzz_target PUBLIC "${CMAKE_SOURCE_DIR}")
target_link_libraries(dpface_fuzz_target PUBLIC dpface_util)

# dpface_fuzz_target(NAME <name> DEPS <libraries the parser lives in>)
function(dpface_fuzz_target)
  cmake_parse_arguments(ARG "" "NAME" "DEPS" ${ARGN})
  set(source "${CMAKE_CURRENT_SOURCE_DIR}/${ARG_NAME}_fuzzer.cc")
  if(DPFACE_BUILD_TESTS)
    add_executable(dpface_fuzz_${ARG_NAME}_test ${source} replay_test.cc mutator.cc)
    target_link_libraries(dpface_fuzz_${ARG_NAME}_test PRIVATE dpface_fuzz_target ${ARG_DEPS}
      GTest::gtest_main)
    target_compile_definitions(dpface_fuzz_${ARG_NAME}_test PRIVATE
      DPFACE_FUZZ_TARGET="${ARG_NAME}"
      DPFACE_FUZZ_REGRESSIONS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/regressions")
    gtest_discover_tests(dpface_fuzz_${ARG_NAME}_test DISCOVERY_TIMEOUT 60
      TEST_PREFIX "${ARG_NAME}." PROPERTIES ENVIRONMENT "QT_QPA_PLATFORM=offscreen")
  endif()
  if(DPFACE_FUZZ)
    add_executable(${ARG_NAME}_fuzzer ${source})
    target_link_libraries(${ARG_NAME}_fuzzer PRIVATE dpface_fuzz_target ${ARG_DEPS})
    target_link_options(${ARG_NAME}_fuzzer PRIVATE -fsanitize=fuzzer)
    add_executable(${ARG_NAME}_seeds ${source} write_seeds_main.cc)
    target_link_libraries(${ARG_NAME}_seeds PRIVATE dpface_fuzz_target ${ARG_DEPS})
    set_target_properties(${ARG_NAME}_fuzzer ${ARG_NAME}_seeds PROPERTIES
      RUNTIME_OUTPUT_DIRECTORY "${CMAKE_BINARY_DIR}/fuzz")
    set_property(GLOBAL APPEND PROPERTY DPFACE_FUZZ_BINARIES ${ARG_NAME}_fuzzer ${ARG_NAME}_seeds)
  endif()
endfunction()

dpface_fuzz_target(NAME tflite_importer DEPS dpface_tflite)
dpface_fuzz_target(NAME npy DEPS dpface_util)
dpface_fuzz_target(NAME reconstruction DEPS dpface_colmap_scene)
dpface_fuzz_target(NAME dense_map DEPS dpface_mvs_bridge)
dpface_fuzz_target(NAME patch_match_config DEPS dpface_mvs_bridge)
dpface_fuzz_target(NAME mesh DEPS dpface_util)
dpface_fuzz_target(NAME fused_points DEPS dpface_mvs_bridge)
dpface_fuzz_target(NAME landmarks DEPS dpface_face_prior)
dpface_fuzz_target(NAME exif DEPS dpface_face_prior)

if(DPFACE_FUZZ)
  get_property(binaries GLOBAL PROPERTY DPFACE_FUZZ_BINARIES)
  add_custom_target(fuzzers DEPENDS ${binaries})
endif()
