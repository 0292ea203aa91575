# The pipelines: dpface's automatic reconstructor (face-prior poses, stereo, fit, Face Pose
# Refinement) and the plain COLMAP SfM/MVS baseline.
dpface_library(NAME colmap_controllers
  DEPS dpface_colmap_scene dpface_flame SQLite::SQLite3)
