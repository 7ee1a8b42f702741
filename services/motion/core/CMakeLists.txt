# Motion stage core: plan (curves in the ball frame) → robot + turntable joint trajectory at the
# bus cycle. Pure C++ (Eigen + Abseil; FCL for collision distances, inside
# fcl_collision_checker.cc only), no gRPC.
find_package(fcl REQUIRED)
# The cell and its arm without the planner (and FCL): what a program that only reads cells,
# trajectories and poses links (inkcell render's --feedback).
add_library(inkcell_motion_model
  cell.cc
  collision_model.cc
  kinematics.cc
  trajectory.cc
)
target_link_libraries(inkcell_motion_model PUBLIC inkcell_common inkcell_plan_types)
add_library(inkcell_motion
  collision_checker.cc
  cubic_spline.cc
  fcl_collision_checker.cc
  jerk_profile.cc
  joint_move.cc
  motion_planner.cc
)
target_link_libraries(inkcell_motion PUBLIC inkcell_motion_model PRIVATE fcl)

# The trajectory's picture for people (trajectory_plot.h): linked by the CLI, the motion service
# (GetTrajectoryPlot) and tests, not by the core.
add_library(inkcell_motion_plot trajectory_plot.cc)
target_link_libraries(inkcell_motion_plot PUBLIC inkcell_motion)

inkcell_test(NAME motion_core_test
  SOURCES kinematics_test.cc cell_test.cc trajectory_test.cc jerk_profile_test.cc
    cubic_spline_test.cc collision_checker_test.cc joint_move_test.cc
  LIBS inkcell_motion inkcell_motion_plot)
inkcell_test(NAME motion_planner_test SOURCES motion_planner_test.cc
  LIBS inkcell_motion inkcell_planning inkcell_scan inkcell_sim COST 12)
# FCL's headers are heavy templates: keep them out of the unity batches.
set_source_files_properties(fcl_collision_checker.cc PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
