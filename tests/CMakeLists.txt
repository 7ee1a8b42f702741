# End-to-end tests of the `inkcell` command-line tool: real processes, real files in a temp dir.
if(INKCELL_BUILD_TESTS)
  inkcell_test(NAME cli_test SOURCES cli_test.cc cli_inspect_test.cc LIBS inkcell_sim inkcell_common)
  target_compile_definitions(cli_test PRIVATE INKCELL_CLI="$<TARGET_FILE:inkcell>")
  add_dependencies(cli_test inkcell)
  # The EtherCAT master and the slave simulator as two processes on a veth pair (root only;
  # skips otherwise), with tshark checking the wire.
  inkcell_test(NAME ecat_veth_test SOURCES ecat_veth_test.cc LIBS inkcell_motion TIMEOUT 120)
  target_compile_definitions(ecat_veth_test PRIVATE INKCELL_CLI="$<TARGET_FILE:inkcell>"
                             INKCELL_ECAT_SIM="$<TARGET_FILE:inkcell-ecat-sim>")
  add_dependencies(ecat_veth_test inkcell inkcell-ecat-sim)
endif()

# The job service over real gRPC (stand-in stage services; the whole cell is the e2e test).
inkcell_test(NAME job_service_test SOURCES job_service_test.cc
  LIBS inkcell_job_server gRPC::grpc++)
inkcell_test(NAME inspection_service_test SOURCES inspection_service_test.cc
  LIBS inkcell_inspection_server inkcell_render gRPC::grpc++)

# The scan and planning services over real gRPC on loopback (in-process servers, the real
# inkcell-scand for the SIGTERM test, openssl-made certificates for TLS/tokens, a Python client).
inkcell_test(NAME stage_services_test
  SOURCES service_test_util.cc scan_service_test.cc planning_service_test.cc
          python_client_test.cc
  LIBS inkcell_scan_server inkcell_planning_server inkcell_sim TIMEOUT 300)
if(TARGET stage_services_test)
  target_compile_definitions(stage_services_test PRIVATE
    INKCELL_SCAND="$<TARGET_FILE:inkcell-scand>"
    INKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(stage_services_test inkcell-scand)
endif()
inkcell_test(NAME motion_service_test SOURCES motion_service_test.cc
  LIBS inkcell_motion_server inkcell_reports inkcell_sim gRPC::grpc++ TIMEOUT 300)
