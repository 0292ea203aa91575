# Everything dense: the COLMAP dense workspace, PatchMatch on CPU, SGBM, fusion I/O.
dpface_library(NAME mvs_bridge
  DEPS dpface_util opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d
  PRIVATE_DEPS flann::flann_cpp)
if(TARGET dpface_mvs_bridge_test)
  target_link_libraries(dpface_mvs_bridge_test PRIVATE dpface_mvs_bridge_testing)  # tests/testing/
endif()
