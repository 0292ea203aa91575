# Morphable models and fitting. Knows nothing of images or COLMAP.
dpface_library(NAME flame DEPS dpface_util Ceres::ceres PRIVATE_DEPS flann::flann_cpp)
if(TARGET dpface_flame_test)
  target_link_libraries(dpface_flame_test PRIVATE dpface_flame_testing)  # tests/testing/
endif()
