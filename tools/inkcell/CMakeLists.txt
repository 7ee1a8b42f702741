# The file contracts are the stages' own: services/scan/core/scan_artifact.h,
# services/planning/core/plan_artifact.h, services/motion/execution/feedback.h.

# Flags: common/command_line.h over Abseil flags; the ones several commands take in cli_flags.cc,
# the others in each command's cmd_*.cc.
add_executable(inkcell
  main.cc
  cli_flags.cc
  scan_input.cc
  cmd_simulate_scan.cc
  cmd_scan.cc
  cmd_plan.cc
  cmd_trajectory.cc
  cmd_demo.cc
  cmd_render.cc
  cmd_inspect.cc
  cmd_execute.cc
)
target_link_libraries(inkcell PRIVATE inkcell_command_line inkcell_sim inkcell_scan inkcell_planning inkcell_motion
                      inkcell_planning_preview inkcell_motion_plot
                      inkcell_inspection inkcell_render inkcell_ethercat inkcell_motion_execution
                      inkcell_ecat_sim inkcell_ecat_sim_execution
                      inkcell_cell gRPC::grpc++)
# `inkcell demo` starts the daemons: build them with the CLI (the motion service as
# inkcell-motiond on a veth pair, inkcell-motiond-sim with the simulator inside otherwise).
add_dependencies(inkcell inkcell-scand inkcell-pland inkcell-motiond inkcell-motiond-sim
                 inkcell-inspectd inkcell-jobd inkcell-ecat-sim)
