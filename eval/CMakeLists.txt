# Synthetic ground truth (renderer, datasets) and the paper's evaluation protocol.
dpface_library(NAME eval
  DEPS dpface_util dpface_flame dpface_face_prior dpface_mvs_bridge opencv_core opencv_imgproc
  opencv_imgcodecs
  PRIVATE_DEPS flann::flann_cpp)

# Measurements of the model fitter (scripts/bench_fit.sh); not part of the test suite. Here, not in
# flame/, because it builds the default model from face_prior's canonical face; it samples its
# clouds with the test fixture tests/testing/synthetic_cloud.h, so it is built with the tests.
if(TARGET dpface_flame_testing)
  add_executable(dpface_fit_benchmark benchmark/fit_benchmark.cc)
  target_link_libraries(dpface_fit_benchmark PRIVATE dpface_flame dpface_face_prior
    dpface_flame_testing)
endif()
