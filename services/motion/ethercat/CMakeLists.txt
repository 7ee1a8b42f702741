# EtherCAT wire layer shared by the master and the slave simulator: frame codec, CoE mailbox
# codec, frame transports (raw socket, in-memory). No gRPC; Abseil only.
add_library(inkcell_ethercat_wire
  frame.cc
  mailbox.cc
  transport.cc
)
target_include_directories(inkcell_ethercat_wire PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(inkcell_ethercat_wire PUBLIC absl::status absl::statusor absl::strings
  absl::time Threads::Threads)

inkcell_test(NAME ethercat_wire_test
  SOURCES frame_test.cc
  LIBS inkcell_ethercat_wire)
