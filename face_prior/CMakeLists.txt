# Images in, observations out: detection, landmarks, TFLite import, mean-face prior, PnP, face
# matching between views.
find_package(OpenCV 4 REQUIRED features2d video)
dpface_library(NAME face_prior
  DEPS dpface_util opencv_core opencv_imgproc opencv_imgcodecs opencv_dnn opencv_calib3d
  PRIVATE_DEPS opengv Ceres::ceres opencv_features2d opencv_video)
