# EtherCAT wire layer shared by the master and the slave simulator: frame codec, CoE mailbox
# codec, frame transports (raw socket, in-memory), the clock of the real-time path (monotonic or
# virtual). No gRPC; Abseil only.
add_library(inkcell_ethercat_wire
  clock.cc
  dc.cc
  frame.cc
  mailbox.cc
  sii.cc
  transport.cc
)
target_include_directories(inkcell_ethercat_wire PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(inkcell_ethercat_wire PUBLIC absl::status absl::statusor absl::strings
  absl::time Threads::Threads)

# ESI (ETG.2000 XML) device descriptions, for the cell file's bus section and the simulator.
find_package(tinyxml2 CONFIG REQUIRED)
add_library(inkcell_ethercat_esi esi.cc)
target_link_libraries(inkcell_ethercat_esi PUBLIC inkcell_ethercat_wire inkcell_common
  PRIVATE tinyxml2::tinyxml2)

inkcell_test(NAME ethercat_wire_test
  SOURCES frame_test.cc esi_test.cc
  LIBS inkcell_ethercat_wire inkcell_ethercat_esi)
if(TARGET ethercat_wire_test)
  target_compile_definitions(ethercat_wire_test PRIVATE INKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# The master: datagram exchange, SDO client, our EthercatBus implementation, the cell's bus
# bring-up, CiA 402, the cyclic executor (executor.h, one concept per file: options, preflight,
# turntable wrap, the jerk-limited move to the start, bus config, the cyclic loop, stop texts, the result
# types, cycle timing) and the repeatability statistics. The feedback record's contract is the
# execution layer's (services/motion/execution/feedback.h).
add_library(inkcell_ethercat
  cia402.cc
  datagram_link.cc
  sdo_client.cc
  master.cc
  cell_bus.cc
  cycle_timing.cc
  cyclic_run.cc
  execution_result.cc
  executor.cc
  executor_bus_config.cc
  executor_options.cc
  held_bus.cc
  preflight.cc
  start_move.cc
  stop_text.cc
  turntable_wrap.cc
  repeatability.cc
)
target_link_libraries(inkcell_ethercat PUBLIC inkcell_ethercat_wire inkcell_ethercat_esi inkcell_motion
  absl::str_format)

# CiA 402 (pure), the clocks, and the master against the slave simulator in-process (in-memory
# link; the synchronous bus on virtual time, one run on the wall clock to compare): ≈ 2 s.
inkcell_test(NAME ethercat_master_test
  SOURCES cia402_test.cc master_test.cc sii_test.cc profile_bringup_test.cc dc_sync_test.cc
    esi_bringup_test.cc held_bus_test.cc
  LIBS inkcell_ethercat inkcell_ecat_sim
  TIMEOUT 60 COST 9)
if(TARGET ethercat_master_test)
  target_compile_definitions(ethercat_master_test PRIVATE INKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()

# The executor's pieces without a bus (stop texts against a bus that only answers the diagnostic
# reads): options, counts and bus config, preflight, turntable wrap, the move to the start, stop
# texts, result names, cycle timing. Milliseconds.
inkcell_test(NAME ethercat_executor_test
  SOURCES executor_options_test.cc preflight_test.cc turntable_wrap_test.cc start_move_test.cc
    stop_text_test.cc execution_result_test.cc cycle_timing_test.cc
  LIBS inkcell_ethercat GTest::gmock)
