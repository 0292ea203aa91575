# COLMAP's files and binary: sparse models (text and binary), the face-prior model, its bundle
# adjustment, the dense workspace and its stereo problem, stereo fusion, the `colmap` subprocess.
dpface_library(NAME colmap_scene
  DEPS dpface_util dpface_face_prior dpface_mvs_bridge
  PRIVATE_DEPS Ceres::ceres)
