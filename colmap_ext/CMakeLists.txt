# The only place our types meet COLMAP's formats and binary, split by role as COLMAP splits
# src/colmap: scene/ (sparse models, the dense workspace, fusion, running `colmap`), controllers/
# (the automatic and baseline reconstructors) and exe/ (the `dpface` command line; only it links
# eval).
add_subdirectory(scene)
add_subdirectory(controllers)
add_subdirectory(exe)
