# The motion service: the gRPC reactor over the execution layer (services/motion/execution:
# trajectory store, operation ledger, execution session, bus), and inkcell-motiond.
add_library(inkcell_motion_server motion_service.cc)
target_link_libraries(inkcell_motion_server PUBLIC inkcell_motion_execution inkcell_motion
  inkcell_planning inkcell_rpc inkcell_proto inkcell_common)

# The production daemon links no simulator: no_simulator.cc defines motion_exec::DaemonSimulator()
# as nullptr, so --bus sim is refused. inkcell-motiond-sim (sim/ecat) is the same main.cc with
# the slave simulator, for simulated cells.
add_executable(inkcell-motiond ../main.cc ../no_simulator.cc)
target_link_libraries(inkcell-motiond PRIVATE inkcell_motion_server)
