# The motion service: the gRPC adapter over services/motion/core (trajectory) and
# services/motion/ethercat (execution), and inkcell-motiond.
add_library(inkcell_motion_server motion_service.cc)
target_link_libraries(inkcell_motion_server PUBLIC inkcell_motion inkcell_ethercat inkcell_ecat_sim
  inkcell_reports inkcell_rpc inkcell_proto inkcell_common)

add_executable(inkcell-motiond ../main.cc)
target_link_libraries(inkcell-motiond PRIVATE inkcell_motion_server)
