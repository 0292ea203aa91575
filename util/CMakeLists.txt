dpface_library(NAME util
  DEPS Eigen3::Eigen glog::glog nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE_DEPS ZLIB::ZLIB opencv_core opencv_imgproc TinyGLTF::TinyGLTF)
# The only sources that need the configured folders (util/models.h).
set_source_files_properties(models.cc PROPERTIES COMPILE_DEFINITIONS
  "DPFACE_MODELS_DIR=\"${DPFACE_MODELS_DIR}\";DPFACE_SHARED_DIR=\"${DPFACE_SHARED_DIR}\"")
