# The file contracts are the stages' own: services/scan/core/scan_artifact.h,
# services/planning/core/plan_artifact.h, services/motion/execution/feedback.h.

# Flags: common/command_line.h over Abseil flags; the ones several commands take in cli_flags.cc,
# the others in each command's cmd_*.cc.
# `inkcell` is a front end that executes `inkcell-COMMAND` beside it (main.cc): each command is
# its own program linking only what it uses, so the point-cloud commands load neither OpenCV nor
# gRPC and `inkcell --help` loads no library of ours at all.
add_executable(inkcell main.cc self_dir.cc)
target_include_directories(inkcell PRIVATE ${PROJECT_SOURCE_DIR})
add_library(inkcell_cli_flags STATIC cli_flags.cc)
target_include_directories(inkcell_cli_flags PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(inkcell_cli_flags PUBLIC absl::flags)
# inkcell_cli_command(COMMAND RUN_FUNCTION SOURCES... LIBS ... [LINE LINE_FUNCTION LINE_SOURCE]):
# the program inkcell-COMMAND. With LINE (a command whose work loads heavy libraries,
# command_stage.h) the work is the program inkcell-COMMAND-worker, and inkcell-COMMAND reads the
# command line (LINE_FUNCTION in LINE_SOURCE builds it) with Abseil's flags alone before executing
# the worker: --help and usage errors without OpenCV or gRPC loaded.
function(inkcell_cli_command command run)
  cmake_parse_arguments(C "" "" "SOURCES;LIBS;LINE" ${ARGN})
  set(program inkcell-${command})
  if(C_LINE)
    list(GET C_LINE 0 line_function)
    list(GET C_LINE 1 line_source)
    set(program inkcell-${command}-worker)
    add_executable(inkcell-${command} front_main.cc command_stage.cc self_dir.cc ${line_source})
    target_compile_definitions(inkcell-${command} PRIVATE
      INKCELL_COMMAND_LINE=${line_function} INKCELL_WORKER="${program}")
    target_link_libraries(inkcell-${command} PRIVATE inkcell_cli_flags inkcell_command_line
                          inkcell_common)
    set_target_properties(inkcell-${command} PROPERTIES
      RULE_LAUNCH_LINK "bash ${PROJECT_SOURCE_DIR}/cmake/link_absl_static.sh")
    add_dependencies(inkcell-${command} ${program})
    add_dependencies(inkcell inkcell-${command})
  endif()
  add_executable(${program} command_main.cc ${C_SOURCES} ${line_source})
  target_compile_definitions(${program} PRIVATE INKCELL_COMMAND_RUN=${run})
  target_link_libraries(${program} PRIVATE inkcell_cli_flags inkcell_command_line
                        inkcell_common ${C_LIBS})
  add_dependencies(inkcell ${program})
endfunction()
inkcell_cli_command(simulate-scan RunSimulateScan SOURCES cmd_simulate_scan.cc LIBS inkcell_sim)
inkcell_cli_command(scan RunScan SOURCES cmd_scan.cc scan_input.cc LIBS inkcell_scan)
inkcell_cli_command(plan RunPlan SOURCES cmd_plan.cc scan_input.cc
  LIBS inkcell_scan inkcell_planning inkcell_planning_preview)
inkcell_cli_command(trajectory RunTrajectory SOURCES cmd_trajectory.cc
  LIBS inkcell_planning inkcell_motion inkcell_motion_plot
  LINE TrajectoryCommandLine cmd_trajectory_line.cc)
inkcell_cli_command(render RunRender SOURCES cmd_render.cc
  LIBS inkcell_sim inkcell_render inkcell_planning)
inkcell_cli_command(inspect RunInspect SOURCES cmd_inspect.cc LIBS inkcell_inspection
  LINE InspectCommandLine cmd_inspect_line.cc)
# The segmenter shipped with the cell (models/inspection/segmenter.json: how it was trained).
foreach(t inkcell-inspect inkcell-inspect-worker)
  target_compile_definitions(${t} PRIVATE
    INKCELL_SHIPPED_SEGMENTER="${PROJECT_SOURCE_DIR}/models/inspection/segmenter.onnx")
endforeach()
inkcell_cli_command(execute RunExecute SOURCES cmd_execute.cc
  LIBS inkcell_motion inkcell_ethercat inkcell_motion_execution inkcell_ecat_sim
       inkcell_ecat_sim_execution LINE ExecuteCommandLine cmd_execute_line.cc)
inkcell_cli_command(demo RunDemo SOURCES cmd_demo.cc self_dir.cc LIBS inkcell_sim inkcell_cell inkcell_rpc
  gRPC::grpc++ LINE DemoCommandLine cmd_demo_line.cc)
# The commands without gRPC (the one library here built on the shared Abseil: OpenCV, protobuf,
# FCL and the image libraries use none, by ldd) link Abseil statically
# (cmake/link_absl_static.sh): ~38 fewer shared objects to map at every start.
foreach(c simulate-scan scan plan trajectory-worker execute-worker render inspect-worker)
  set_target_properties(inkcell-${c} PROPERTIES
    RULE_LAUNCH_LINK "bash ${PROJECT_SOURCE_DIR}/cmake/link_absl_static.sh")
endforeach()
# `inkcell demo` starts the daemons: build them with the CLI (the motion service as
# inkcell-motiond on a veth pair, inkcell-motiond-sim with the simulator inside otherwise).
add_dependencies(inkcell inkcell-scand inkcell-pland inkcell-motiond inkcell-motiond-sim
                 inkcell-inspectd inkcell-jobd inkcell-ecat-sim)
