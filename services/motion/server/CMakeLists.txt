# The motion service: the gRPC reactor over the execution layer (services/motion/execution:
# trajectory store, operation ledger, execution session, bus), and inkcell-motiond.
add_library(inkcell_motion_server motion_service.cc)
target_link_libraries(inkcell_motion_server PUBLIC inkcell_motion_execution inkcell_motion
  inkcell_planning inkcell_rpc inkcell_proto inkcell_common)

add_executable(inkcell-motiond ../main.cc)
target_link_libraries(inkcell-motiond PRIVATE inkcell_motion_server)
