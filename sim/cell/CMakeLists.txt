# The cell in simulation as processes (the daemons on loopback, the EtherCAT simulator on a veth
# pair or in-process) and its simulated camera: used by `inkcell demo` and the end-to-end tests.
add_library(inkcell_cell child_process.cc simulated_cell.cc sim_camera.cc)
target_include_directories(inkcell_cell PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(inkcell_cell PUBLIC inkcell_proto inkcell_render inkcell_inspection
  inkcell_motion inkcell_sim inkcell_common absl::status absl::statusor absl::strings absl::time
  Threads::Threads)
