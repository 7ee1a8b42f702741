# The motion service: the gRPC reactor over the execution layer (services/motion/execution:
# trajectory store, operation ledger, execution session, bus), and inkcell-motiond.
# The motion service's plans from the planning service's store (plan_source.h): the one link to
# it.
add_library(inkcell_stored_plan_source stored_plan_source.cc)
target_link_libraries(inkcell_stored_plan_source PUBLIC inkcell_plan_store)

add_library(inkcell_motion_server motion_service.cc motion_metrics.cc)
target_link_libraries(inkcell_motion_server PUBLIC inkcell_motion_execution inkcell_motion
  inkcell_motion_plot inkcell_stored_plan_source inkcell_rpc inkcell_proto inkcell_common)

# The production daemon links no simulator: no_simulator.cc defines motion_exec::DaemonSimulator()
# as nullptr, so --bus sim is refused. inkcell-motiond-sim (sim/ecat) is the same main.cc with
# the slave simulator, for simulated cells.
add_executable(inkcell-motiond ../main.cc ../no_simulator.cc)
target_link_libraries(inkcell-motiond PRIVATE inkcell_daemon inkcell_motion_server)
