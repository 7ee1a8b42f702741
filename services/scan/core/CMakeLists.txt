# Scan stage core: pure C++ (Eigen + Abseil), no gRPC, no PCL.
add_library(inkcell_scan
  ball_frame.cc
  groove_extractor.cc
  local_surface.cc
  outlier_filter.cc
  scan_artifact.cc
  scan_stage.cc
  sphere_fit.cc
  voxel_filter.cc
)
target_link_libraries(inkcell_scan PUBLIC inkcell_common)
# No errno from sqrt & co. (nothing here reads it): the call-free sqrt lets the outlier filter's
# pair loop vectorise; results are unchanged (IEEE sqrt is exact either way).
target_compile_options(inkcell_scan PRIVATE -fno-math-errno)

inkcell_test(NAME scan_core_test
  SOURCES sphere_fit_test.cc voxel_filter_test.cc outlier_filter_test.cc groove_extractor_test.cc
    local_surface_test.cc
  LIBS inkcell_scan)
inkcell_test(NAME scan_artifact_test SOURCES scan_artifact_test.cc LIBS inkcell_scan GTest::gmock)
inkcell_test(NAME scan_stage_test SOURCES scan_stage_test.cc LIBS inkcell_scan inkcell_sim
  COST 8)
