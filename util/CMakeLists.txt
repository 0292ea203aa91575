dpface_library(NAME util
  DEPS Eigen3::Eigen glog::glog nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE_DEPS ZLIB::ZLIB opencv_core opencv_imgproc)
