# The scan service: storage + request flow without gRPC (inkcell_scan_store, also read by the
# planning service), the gRPC adapter (inkcell_scan_server) and the daemon inkcell-scand.
add_library(inkcell_scan_store scan_store.cc)
target_link_libraries(inkcell_scan_store PUBLIC inkcell_scan inkcell_common)

add_library(inkcell_scan_server scan_service.cc)
target_link_libraries(inkcell_scan_server PUBLIC inkcell_scan_store inkcell_rpc inkcell_proto)

add_executable(inkcell-scand ../main.cc)
target_link_libraries(inkcell-scand PRIVATE inkcell_daemon inkcell_scan_server)

inkcell_test(NAME scan_store_test SOURCES scan_store_test.cc
  LIBS inkcell_scan_store inkcell_sim GTest::gmock)
