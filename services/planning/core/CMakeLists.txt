# The plan's types (plan.h: ink curves, transitions, coverage), header only: what the motion
# stage needs of a plan, without the planning algorithms.
add_library(inkcell_plan_types INTERFACE)
target_link_libraries(inkcell_plan_types INTERFACE inkcell_common)

# Planning stage core: groove points (ball frame) → ordered, smooth ink curves with tool poses.
# Pure C++ (Eigen + Abseil), no gRPC, no PCL.
add_library(inkcell_planning
  bspline.cc
  continuation.cc
  cross_section.cc
  floor_profile.cc
  hand_eye.cc
  junctions.cc
  path_points.cc
  plan_artifact.cc
  plan_artifact_write.cc
  plan_check.cc
  planner.cc
  slicer.cc
  topology.cc
)
target_link_libraries(inkcell_planning PUBLIC inkcell_plan_types inkcell_common)

# The plan's picture for people (preview.h): linked by the CLI, the planning service's store and
# tests, not by the core.
add_library(inkcell_planning_preview preview.cc)
target_link_libraries(inkcell_planning_preview PUBLIC inkcell_planning)

inkcell_test(NAME planning_core_test
  SOURCES bspline_test.cc cross_section_test.cc hand_eye_test.cc plan_check_test.cc slicer_test.cc
  LIBS inkcell_planning)
inkcell_test(NAME planning_stage_test SOURCES planner_test.cc
  LIBS inkcell_planning inkcell_scan inkcell_sim COST 8)
inkcell_test(NAME plan_artifact_test SOURCES plan_artifact_test.cc
  LIBS inkcell_planning GTest::gmock)
inkcell_test(NAME plan_reader_test SOURCES plan_reader_test.cc LIBS inkcell_planning)
if(TARGET plan_reader_test)
  target_compile_definitions(plan_reader_test PRIVATE INKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
inkcell_test(NAME planning_preview_test SOURCES preview_test.cc LIBS inkcell_planning_preview)
inkcell_test(NAME planning_layouts_test SOURCES real_layouts_test.cc
  LIBS inkcell_planning inkcell_planning_preview inkcell_scan inkcell_sim COST 24)
