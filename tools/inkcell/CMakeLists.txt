add_library(inkcell_cli_args args.cc)
target_include_directories(inkcell_cli_args PUBLIC ${PROJECT_SOURCE_DIR})

add_executable(inkcell
  main.cc
  reports.cc
  scan_input.cc
  cmd_simulate_scan.cc
  cmd_scan.cc
  cmd_plan.cc
  cmd_trajectory.cc
  plan_reader.cc
  cmd_demo.cc
)
target_link_libraries(inkcell PRIVATE inkcell_cli_args inkcell_sim inkcell_scan inkcell_planning inkcell_motion)
