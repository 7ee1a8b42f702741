# feedback.csv, the execution record's contract (feedback.h: writer, strict reader, schema
# version), on the executor's result types (services/motion/ethercat/execution_result.h). Its own
# library: the renderer and the simulated camera read it without the rest of the layer.
add_library(inkcell_motion_feedback feedback.cc)
target_link_libraries(inkcell_motion_feedback PUBLIC inkcell_ethercat inkcell_common
  absl::str_format)

inkcell_test(NAME feedback_test SOURCES feedback_test.cc LIBS inkcell_motion_feedback GTest::gmock)

# The execution layer: the rules of running trajectories on the drives, without gRPC — the
# trajectory store, the operation ledger (never run an operation twice), the execution session
# (one at a time, progress, stop) and the bus opened from one --bus value with one tolerance
# policy. Used by the motion daemon and `inkcell execute` alike. No simulator is linked here:
# a program that offers --bus sim passes one (sim/ecat: inkcell_ecat_sim_execution).
add_library(inkcell_motion_execution
  execution_bus.cc
  execution_session.cc
  operation_ledger.cc
  trajectory_store.cc
)
target_link_libraries(inkcell_motion_execution PUBLIC inkcell_motion_feedback inkcell_ethercat
  inkcell_motion inkcell_common)

# Bus spec parsing and the tolerance policy, the ledger (never twice, also after reopening and
# between threads), the session on the in-process simulator (one at a time, Stop, progress,
# the ledger's records) and the trajectory store's checks: a few seconds.
inkcell_test(NAME motion_execution_test
  SOURCES execution_bus_test.cc operation_ledger_test.cc execution_session_test.cc
    trajectory_store_test.cc
  LIBS inkcell_motion_execution inkcell_ecat_sim_execution
  TIMEOUT 60)
