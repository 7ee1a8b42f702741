# The EtherCAT slave simulator: emulated ESCs, CoE SDO server, CiA 402 drive model, valve I/O
# slave and the chain that answers frames (library, usable in-process over the in-memory
# transport), plus the `inkcell-ecat-sim` program that serves it on a network interface.
add_library(inkcell_ecat_sim
  sim_options.cc
  esc.cc
  sii_image.cc
  object_dictionary.cc
  sdo_server.cc
  sdo_info.cc
  device_profiles.cc
  esi_device.cc
  cia402_drive.cc
  drive_slave.cc
  io_slave.cc
  slave_chain.cc
  in_process_bus.cc
)
target_include_directories(inkcell_ecat_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(inkcell_ecat_sim PUBLIC inkcell_ethercat_wire inkcell_ethercat_esi inkcell_common
  absl::status absl::statusor absl::strings Threads::Threads)

# The simulator as the motion execution layer's --bus sim, for the programs that offer one.
add_library(inkcell_ecat_sim_execution execution_simulator.cc)
target_link_libraries(inkcell_ecat_sim_execution PUBLIC inkcell_ecat_sim inkcell_motion_execution)

add_executable(inkcell-ecat-sim main.cc)
target_link_libraries(inkcell-ecat-sim PRIVATE inkcell_ecat_sim inkcell_command_line)

# inkcell-motiond-sim: the motion daemon (services/motion/main.cc) with this simulator behind
# --bus sim, for the simulated cell, the demo and the tests. The production inkcell-motiond
# (services/motion/server) links none.
add_executable(inkcell-motiond-sim ${PROJECT_SOURCE_DIR}/services/motion/main.cc
               motiond_simulator.cc)
target_link_libraries(inkcell-motiond-sim
  PRIVATE inkcell_daemon inkcell_motion_server inkcell_ecat_sim_execution)

inkcell_test(NAME ecat_sim_test
  SOURCES esc_test.cc sii_image_test.cc sdo_server_test.cc sdo_info_test.cc device_profiles_test.cc sii_driven_bringup_test.cc pcap_tshark_test.cc cia402_drive_test.cc slave_chain_test.cc
  LIBS inkcell_ecat_sim
  TIMEOUT 60)
