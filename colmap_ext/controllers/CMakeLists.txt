# The pipelines: dpface's automatic reconstructor (face-prior poses, stereo, fit, Face Pose
# Refinement) and the plain COLMAP SfM/MVS baseline.
dpface_library(NAME colmap_controllers
  DEPS dpface_colmap_scene dpface_flame dpface_eval SQLite::SQLite3)

# The report page's style and script, embedded as C++ sources generated in the build folder
# (report_page_assets.h).
foreach(asset "report.css:ReportPageStyle" "report.js:ReportPageScript")
  string(REPLACE ":" ";" asset "${asset}")
  list(GET asset 0 file)
  list(GET asset 1 function)
  set(input "${CMAKE_CURRENT_SOURCE_DIR}/report_page/${file}")
  set(output "${CMAKE_CURRENT_BINARY_DIR}/report_page/${file}.cc")
  add_custom_command(OUTPUT "${output}"
    COMMAND "${CMAKE_COMMAND}" -DINPUT=${input} -DOUTPUT=${output} -DFUNCTION=${function}
            -P "${CMAKE_CURRENT_SOURCE_DIR}/report_page/embed_file.cmake"
    DEPENDS "${input}" "${CMAKE_CURRENT_SOURCE_DIR}/report_page/embed_file.cmake"
    COMMENT "Embedding report_page/${file}" VERBATIM)
  target_sources(dpface_colmap_controllers PRIVATE "${output}")
endforeach()
