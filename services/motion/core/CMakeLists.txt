# Motion stage core: plan (curves in the ball frame) → robot + turntable joint trajectory at the
# bus cycle. Pure C++ (Eigen + Abseil), no gRPC.
add_library(inkcell_motion
  cell.cc
  cubic_spline.cc
  jerk_profile.cc
  kinematics.cc
  motion_planner.cc
  trajectory.cc
)
target_link_libraries(inkcell_motion PUBLIC inkcell_common inkcell_plan_types)

# The trajectory's picture for people (trajectory_plot.h): linked by the CLI and tests, not by the
# core or the daemons.
add_library(inkcell_motion_plot trajectory_plot.cc)
target_link_libraries(inkcell_motion_plot PUBLIC inkcell_motion)

inkcell_test(NAME motion_core_test
  SOURCES kinematics_test.cc cell_test.cc trajectory_test.cc jerk_profile_test.cc
    cubic_spline_test.cc
  LIBS inkcell_motion inkcell_motion_plot)
inkcell_test(NAME motion_planner_test SOURCES motion_planner_test.cc
  LIBS inkcell_motion inkcell_planning inkcell_scan inkcell_sim)
