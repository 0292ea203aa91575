# The TFLite runtime: a reader of .tflite files, their import onto OpenCV DNN, and MediaPipe's
# image-to-tensor crop.
dpface_library(NAME tflite
  DEPS dpface_util opencv_core opencv_dnn)
