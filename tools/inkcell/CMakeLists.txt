# The file contracts are the stages' own: services/scan/core/scan_artifact.h,
# services/planning/core/plan_artifact.h, services/motion/execution/feedback.h.

# Flags: common/command_line.h over Abseil flags; the ones several commands take in cli_flags.cc,
# the others in each command's cmd_*.cc.
# `inkcell` is a front end that executes `inkcell-COMMAND` beside it (main.cc): each command is
# its own program linking only what it uses, so the point-cloud commands load neither OpenCV nor
# gRPC and `inkcell --help` loads no library of ours at all.
add_executable(inkcell main.cc)
add_library(inkcell_cli_flags STATIC cli_flags.cc)
target_include_directories(inkcell_cli_flags PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(inkcell_cli_flags PUBLIC absl::flags)
# inkcell_cli_command(COMMAND RUN_FUNCTION SOURCES... LIBS ...): the program inkcell-COMMAND.
function(inkcell_cli_command command run)
  cmake_parse_arguments(C "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(inkcell-${command} command_main.cc ${C_SOURCES})
  target_compile_definitions(inkcell-${command} PRIVATE INKCELL_COMMAND_RUN=${run})
  target_link_libraries(inkcell-${command} PRIVATE inkcell_cli_flags inkcell_command_line
                        inkcell_common ${C_LIBS})
  add_dependencies(inkcell inkcell-${command})
endfunction()
inkcell_cli_command(simulate-scan RunSimulateScan SOURCES cmd_simulate_scan.cc LIBS inkcell_sim)
inkcell_cli_command(scan RunScan SOURCES cmd_scan.cc scan_input.cc LIBS inkcell_scan)
inkcell_cli_command(plan RunPlan SOURCES cmd_plan.cc scan_input.cc
  LIBS inkcell_scan inkcell_planning inkcell_planning_preview)
inkcell_cli_command(trajectory RunTrajectory SOURCES cmd_trajectory.cc
  LIBS inkcell_planning inkcell_motion inkcell_motion_plot)
inkcell_cli_command(render RunRender SOURCES cmd_render.cc
  LIBS inkcell_sim inkcell_render inkcell_planning)
inkcell_cli_command(inspect RunInspect SOURCES cmd_inspect.cc LIBS inkcell_inspection)
# The segmenter shipped with the cell (models/inspection/segmenter.json: how it was trained).
target_compile_definitions(inkcell-inspect PRIVATE
  INKCELL_SHIPPED_SEGMENTER="${PROJECT_SOURCE_DIR}/models/inspection/segmenter.onnx")
inkcell_cli_command(execute RunExecute SOURCES cmd_execute.cc
  LIBS inkcell_motion inkcell_ethercat inkcell_motion_execution inkcell_ecat_sim
       inkcell_ecat_sim_execution)
inkcell_cli_command(demo RunDemo SOURCES cmd_demo.cc LIBS inkcell_sim inkcell_cell inkcell_rpc
  gRPC::grpc++)
# The commands without gRPC (the one library here built on the shared Abseil: OpenCV, protobuf,
# FCL and the image libraries use none, by ldd) link Abseil statically
# (cmake/link_absl_static.sh): ~38 fewer shared objects to map at every start.
foreach(c simulate-scan scan plan trajectory execute render inspect)
  set_target_properties(inkcell-${c} PROPERTIES
    RULE_LAUNCH_LINK "bash ${PROJECT_SOURCE_DIR}/cmake/link_absl_static.sh")
endforeach()
# `inkcell demo` starts the daemons: build them with the CLI (the motion service as
# inkcell-motiond on a veth pair, inkcell-motiond-sim with the simulator inside otherwise).
add_dependencies(inkcell inkcell-scand inkcell-pland inkcell-motiond inkcell-motiond-sim
                 inkcell-inspectd inkcell-jobd inkcell-ecat-sim)
