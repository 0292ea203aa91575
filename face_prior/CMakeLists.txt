# Images in, observations out: detection, landmarks, mean-face prior, PnP, face matching between
# views. The TFLite runtime the detector and FaceMesh run on is its own library (tflite/).
find_package(OpenCV 4 REQUIRED features2d video aruco)
add_subdirectory(tflite)
dpface_library(NAME face_prior
  DEPS dpface_util dpface_tflite opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d
  PRIVATE_DEPS opengv Ceres::ceres opencv_features2d opencv_video opencv_aruco)
