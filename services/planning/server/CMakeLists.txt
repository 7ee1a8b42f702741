# The planning service: storage + request flow without gRPC (inkcell_plan_store), the gRPC
# adapter (inkcell_planning_server) and the daemon inkcell-pland.
add_library(inkcell_plan_store plan_store.cc)
target_link_libraries(inkcell_plan_store PUBLIC inkcell_planning inkcell_planning_preview)
# The plan store's scans from the scan service's store (scan_source.h): the one link to it.
add_library(inkcell_stored_scan_source stored_scan_source.cc)
target_link_libraries(inkcell_stored_scan_source PUBLIC inkcell_plan_store inkcell_scan_store)

add_library(inkcell_planning_server planning_service.cc)
target_link_libraries(inkcell_planning_server PUBLIC inkcell_plan_store inkcell_stored_scan_source
  inkcell_rpc inkcell_proto)

add_executable(inkcell-pland ../main.cc)
target_link_libraries(inkcell-pland PRIVATE inkcell_daemon inkcell_planning_server)

inkcell_test(NAME plan_store_test SOURCES plan_store_test.cc
  LIBS inkcell_plan_store inkcell_stored_scan_source inkcell_sim GTest::gmock)
