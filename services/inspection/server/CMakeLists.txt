# The inspection service: the gRPC adapter over services/inspection/core and inkcell-inspectd.
add_library(inkcell_inspection_server inspection_service.cc)
target_link_libraries(inkcell_inspection_server PUBLIC inkcell_inspection inkcell_rpc inkcell_proto
  inkcell_common)

add_executable(inkcell-inspectd ../main.cc)
target_link_libraries(inkcell-inspectd PRIVATE inkcell_daemon inkcell_inspection_server)
