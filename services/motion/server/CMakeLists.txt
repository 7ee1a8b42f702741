# The motion service: the gRPC reactor over the execution layer (services/motion/execution:
# trajectory store, operation ledger, execution session, bus), and inkcell-motiond.
add_library(inkcell_motion_server motion_service.cc)
target_link_libraries(inkcell_motion_server PUBLIC inkcell_motion_execution inkcell_motion
  inkcell_planning inkcell_rpc inkcell_proto inkcell_common)

# --bus sim: the daemon is linked with the slave simulator (sim/ecat), which defines
# motion_exec::DaemonSimulator(); the service's sources never name it.
add_executable(inkcell-motiond ../main.cc)
target_link_libraries(inkcell-motiond PRIVATE inkcell_motion_server inkcell_ecat_sim_execution)
