cmake_minimum_required(VERSION 3.25)
project(dpface VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()
set_property(GLOBAL PROPERTY GLOBAL_DEPENDS_NO_CYCLES ON)
# Position-independent code: the Python module (python/) links the static libraries.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(DPFACE_BUILD_TESTS "Build the tests" ON)
option(DPFACE_NATIVE "Compile for this CPU (-march=native)" OFF)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Ceres REQUIRED)
find_package(OpenCV 4 REQUIRED core imgproc imgcodecs dnn calib3d)
find_package(opengv REQUIRED)
find_package(flann REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(glog REQUIRED)
find_package(ZLIB REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(TinyGLTF REQUIRED)  # Debian's libtinygltf-dev: util/gltf.h

add_compile_options(-Wall -Wextra -Wno-unused-parameter -Wno-sign-compare)
if(DPFACE_NATIVE)
  add_compile_options(-march=native)
endif()

# Where the runtime finds the models fetched by scripts/setup.sh and where tests find ../shared.
set(DPFACE_MODELS_DIR "${CMAKE_SOURCE_DIR}/models" CACHE PATH "Folder of the fetched models")
set(DPFACE_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "The shared data folder (tests; the runtime default of util/models.h SharedDataDir)")

if(DPFACE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

# dpface_library(NAME <name> DEPS <public deps> PRIVATE_DEPS <private deps>)
# Builds every *.cc in the calling folder that is not a *_test.cc into the library `dpface_<name>`,
# and every *_test.cc into one test binary `dpface_<name>_test`.
function(dpface_library)
  cmake_parse_arguments(ARG "" "NAME" "DEPS;PRIVATE_DEPS" ${ARGN})
  file(GLOB srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
  file(GLOB tests CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc")
  list(REMOVE_ITEM srcs ${tests} "${CMAKE_CURRENT_SOURCE_DIR}/main.cc")
  if(NOT srcs)  # a library whose first source has not landed yet
    set(srcs "${CMAKE_CURRENT_BINARY_DIR}/empty_${ARG_NAME}.cc")
    file(WRITE "${srcs}" "namespace dpface {}\n")
  endif()
  add_library(dpface_${ARG_NAME} STATIC ${srcs})
  target_include_directories(dpface_${ARG_NAME} PUBLIC "${CMAKE_SOURCE_DIR}")
  target_link_libraries(dpface_${ARG_NAME} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  if(DPFACE_BUILD_TESTS AND tests)
    add_executable(dpface_${ARG_NAME}_test ${tests})
    target_link_libraries(dpface_${ARG_NAME}_test PRIVATE dpface_${ARG_NAME} dpface_testing
      GTest::gtest_main)
    gtest_discover_tests(dpface_${ARG_NAME}_test DISCOVERY_TIMEOUT 60
      PROPERTIES ENVIRONMENT "QT_QPA_PLATFORM=offscreen")
  endif()
endfunction()

add_subdirectory(util)
if(DPFACE_BUILD_TESTS)
  add_subdirectory(tests)
endif()
add_subdirectory(flame)
add_subdirectory(face_prior)
add_subdirectory(mvs_bridge)
add_subdirectory(eval)
add_subdirectory(colmap_ext)
add_subdirectory(fuzz)
add_subdirectory(python)
