# End-to-end tests of the `inkcell` command-line tool: real processes, real files in a temp dir.
if(INKCELL_BUILD_TESTS)
  inkcell_test(NAME cli_test SOURCES cli_test.cc cli_inspect_test.cc LIBS inkcell_sim inkcell_common
               COST 15)
  target_compile_definitions(cli_test PRIVATE INKCELL_CLI="$<TARGET_FILE:inkcell>")
  add_dependencies(cli_test inkcell)
  # The EtherCAT master and the slave simulator as two processes on a veth pair (root only;
  # skips otherwise), with tshark checking the wire. On the wall clock, as a real bus.
  inkcell_test(NAME ecat_veth_test SOURCES ecat_veth_test.cc LIBS inkcell_motion TIMEOUT 120
               LABELS wall-clock COST 10)
  target_compile_definitions(ecat_veth_test PRIVATE INKCELL_CLI="$<TARGET_FILE:inkcell>"
                             INKCELL_ECAT_SIM="$<TARGET_FILE:inkcell-ecat-sim>"
                             INKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(ecat_veth_test inkcell inkcell-ecat-sim)
endif()

# The job service over real gRPC (stand-in stage services; the whole cell is the e2e test).
inkcell_test(NAME job_service_test SOURCES job_service_test.cc
  LIBS inkcell_job_server gRPC::grpc++)
# inkcell-jobd as a process: SIGTERM with a stage call hanging.
inkcell_test(NAME jobd_shutdown_test SOURCES jobd_shutdown_test.cc
  LIBS inkcell_job_server inkcell_cell gRPC::grpc++)
if(TARGET jobd_shutdown_test)
  target_compile_definitions(jobd_shutdown_test PRIVATE INKCELL_JOBD="$<TARGET_FILE:inkcell-jobd>")
  add_dependencies(jobd_shutdown_test inkcell-jobd)
endif()
# inkcell-jobd as a process on PostgreSQL (the test starts its own server): kill -9 mid-write,
# restart, a second cell on the same database.
inkcell_test(NAME jobd_postgres_test SOURCES jobd_postgres_test.cc
  LIBS inkcell_job_server inkcell_cell inkcell_postgres_test_server gRPC::grpc++)
if(TARGET jobd_postgres_test)
  target_compile_definitions(jobd_postgres_test PRIVATE INKCELL_JOBD="$<TARGET_FILE:inkcell-jobd>")
  add_dependencies(jobd_postgres_test inkcell-jobd)
endif()
# The planning service with a recipe's values inline (as the job service sends a stored recipe).
inkcell_test(NAME planning_recipe_test SOURCES service_test_util.cc planning_recipe_test.cc
  LIBS inkcell_scan_server inkcell_planning_server inkcell_sim TIMEOUT 300)
inkcell_test(NAME inspection_service_test SOURCES inspection_service_test.cc
  LIBS inkcell_inspection_server inkcell_render gRPC::grpc++)

# The scan and planning services over real gRPC on loopback (in-process servers, the real
# inkcell-scand for the SIGTERM test, openssl-made certificates for TLS/tokens, a Python client).
inkcell_test(NAME stage_services_test
  SOURCES service_test_util.cc scan_service_test.cc scan_file_root_test.cc
          planning_service_test.cc python_client_test.cc
  LIBS inkcell_scan_server inkcell_planning_server inkcell_sim TIMEOUT 300)
if(TARGET stage_services_test)
  target_compile_definitions(stage_services_test PRIVATE
    INKCELL_SCAND="$<TARGET_FILE:inkcell-scand>"
    INKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(stage_services_test inkcell-scand)
endif()
# The simulator in-process on virtual time: ≈ 2 s.
inkcell_test(NAME motion_service_test SOURCES motion_service_test.cc arc_plan.cc
  LIBS inkcell_motion_server inkcell_ecat_sim_execution inkcell_planning inkcell_scan inkcell_sim
    gRPC::grpc++ TIMEOUT 60)
# The rpc bootstrap over real gRPC: stuck pool → NOT_SERVING, throwing handler → INTERNAL,
# bounded shutdown with a call stuck for good.
inkcell_test(NAME rpc_server_test SOURCES rpc_server_test.cc
  LIBS inkcell_rpc inkcell_proto gRPC::grpc++ TIMEOUT 300)
# Rotation without a restart over real gRPC: certificate, key and tokens file replaced while
# clients call (none with a valid token fails), a token's expiry; health below the free-space
# floor on a filled tmpfs (skipped where it cannot mount). A few seconds (the token expiry and
# the providers' one-second re-reads are waited for).
inkcell_test(NAME rotation_test SOURCES rotation_test.cc service_test_util.cc
  LIBS inkcell_scan_server inkcell_planning_server inkcell_sim gRPC::grpc++ TIMEOUT 120)
# `inkcell trajectory` as a process: ink speeds it must refuse (exit code and message).
inkcell_test(NAME cli_trajectory_test SOURCES cli_trajectory_test.cc arc_plan.cc
  LIBS inkcell_planning inkcell_scan inkcell_motion inkcell_common)
if(TARGET cli_trajectory_test)
  target_compile_definitions(cli_trajectory_test PRIVATE INKCELL_CLI="$<TARGET_FILE:inkcell>")
  add_dependencies(cli_trajectory_test inkcell)
endif()

# The whole cell as processes (the five daemons, the EtherCAT simulator inside the motion
# service, inkcell-motiond-sim, on virtual time, SQLite, the simulated camera): 5 balls from a
# C++ client, 5 from a Python client, and a 10-ball run with 20 kill -9s of inkcell-jobd. ≈ 2 min
# on 2 cores (a ball ≈ 5.5 s, its 15–29 s of motion 0.15–0.3 s of it; was ≈ 8.5 min on the wall
# clock). The C++ client's balls are imaged at the camera's 1296 × 972; the Python client's and
# the crash test's at 648 × 486 (they judge the protocol and crash safety, not the images): about
# half their CPU.
inkcell_test(NAME cell_e2e_test SOURCES cell_e2e_test.cc
  LIBS inkcell_cell inkcell_job inkcell_sim inkcell_common gRPC::grpc++ SQLite::SQLite3
       nlohmann_json::nlohmann_json PkgConfig::HTTPLIB
  TIMEOUT 360 LABELS e2e)
if(TARGET cell_e2e_test)
  target_compile_definitions(cell_e2e_test PRIVATE INKCELL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(cell_e2e_test inkcell-scand inkcell-pland inkcell-motiond
                   inkcell-motiond-sim inkcell-inspectd inkcell-jobd inkcell-ecat-sim)
  # The five-ball runs and the crash test (cell_crash_test) run beside other tests: on virtual
  # time no cycle can be late, and a loaded machine only lengthens the stages the crash test aims
  # its kills at (all 20 land at load 13). Costs make CTest start the long entries first, so no
  # long test is left running alone at the end.
  set_tests_properties(cell_e2e_test PROPERTIES COST 75)
  # Everything but the crash test (a new suite in the file runs here without a change).
  set_property(TEST cell_e2e_test APPEND PROPERTY ENVIRONMENT "GTEST_FILTER=-CellCrashTest.*")
  add_test(NAME cell_crash_test COMMAND cell_e2e_test --gtest_filter=CellCrashTest.*)
  set_tests_properties(cell_crash_test PROPERTIES TIMEOUT 300 LABELS e2e COST 30)
  # One ball through the same cell on the wall clock: the simulator as a process on a veth pair,
  # the production motion service (inkcell-motiond) on a raw socket (root; skips otherwise).
  # ≈ 35 s; alone, as a real-time bus on a shared 2-core machine needs.
  add_test(NAME cell_veth_test COMMAND cell_e2e_test --gtest_also_run_disabled_tests
                                       --gtest_filter=CellVethTest.*)
  set_tests_properties(cell_veth_test PROPERTIES TIMEOUT 300 LABELS "e2e;wall-clock"
                       RUN_SERIAL TRUE COST 35)
endif()

# The attack suite: the hardening probes (FIFOs, /dev/zero, symlink races, traversal, huge and
# NaN numbers, 10 k-character ids, stream floods, SIGTERM in flight) against the five daemons
# as processes; no daemon dies, health stays truthful, nothing outside the roots is touched,
# RSS stays bounded. ≈ 1–2 min when the daemons hold; stalled daemons cost their deadlines.
inkcell_test(NAME attack_test SOURCES attack_test.cc attack/daemon.cc attack/attack_util.cc
  LIBS inkcell_render inkcell_inspection inkcell_sim inkcell_rpc inkcell_proto inkcell_common
       gRPC::grpc++
  TIMEOUT 900)
if(TARGET attack_test)
  target_compile_definitions(attack_test PRIVATE
    INKCELL_SCAND="$<TARGET_FILE:inkcell-scand>" INKCELL_PLAND="$<TARGET_FILE:inkcell-pland>"
    INKCELL_MOTIOND="$<TARGET_FILE:inkcell-motiond-sim>"
    INKCELL_INSPECTD="$<TARGET_FILE:inkcell-inspectd>" INKCELL_JOBD="$<TARGET_FILE:inkcell-jobd>")
  add_dependencies(attack_test inkcell-scand inkcell-pland inkcell-motiond-sim inkcell-inspectd
                   inkcell-jobd)
  set_tests_properties(attack_test PROPERTIES COST 65)
endif()

if(INKCELL_BUILD_TESTS)
  # Layering (DESIGN.md §2) on the sources: common/ and services/ include no sim/, tools/ or
  # tests/ (unit tests beside the code may use the simulators). Instant.
  add_test(NAME layering_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layering_test.sh ${PROJECT_SOURCE_DIR})
  # On the built daemons: none links a simulator, inkcell-motiond refuses --bus sim naming
  # inkcell-motiond-sim, and both motion builds' --help say which they are. Under a second.
  add_test(NAME daemon_builds_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/daemon_builds_test.sh
                   $<TARGET_FILE:inkcell-motiond> $<TARGET_FILE:inkcell-motiond-sim>
                   $<TARGET_FILE:inkcell-scand> $<TARGET_FILE:inkcell-pland>
                   $<TARGET_FILE:inkcell-inspectd> $<TARGET_FILE:inkcell-jobd>)
  # The production configuration (no tests, no benchmarks), as the image builder runs it
  # (docker/Dockerfile): a CMake file that assumes test targets exist fails here, not in an
  # image build. Configure only, in the build tree; 5-10 s.
  add_test(NAME production_configure_test
           COMMAND ${CMAKE_COMMAND} -S ${PROJECT_SOURCE_DIR}
                   -B ${CMAKE_CURRENT_BINARY_DIR}/production-configure -G ${CMAKE_GENERATOR}
                   -DCMAKE_BUILD_TYPE=Release -DINKCELL_BUILD_TESTS=OFF
                   -DINKCELL_BUILD_BENCHMARKS=OFF)
  set_tests_properties(layering_test daemon_builds_test production_configure_test
                       PROPERTIES TIMEOUT 60)
  # The cell in containers: runtime images from these binaries (docker/Dockerfile), compose
  # through podman's socket with inkcell-motiond-sim, TLS and tokens, one ball to PASSED, down -v
  # leaving nothing. Root + podman + docker-compose (tools/deps.sh); skips otherwise. ≈ 1.5-2 min
  # with the base image made (by docker/base-image.sh, 1-3 min, once per content tag).
  add_test(NAME container_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/container_test.sh ${PROJECT_SOURCE_DIR}
                   ${PROJECT_BINARY_DIR})
  # Mostly waiting on podman, so it shares the machine with the unit tests; started first.
  set_tests_properties(container_test PROPERTIES TIMEOUT 600 SKIP_RETURN_CODE 77
                       LABELS "e2e;container" COST 100)
  # Logs are stderr only and bounded by the runtime (deploy/compose.yaml); a daemon run writes
  # no file outside its data directory. Seconds.
  add_test(NAME log_bounds_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/log_bounds_test.sh ${PROJECT_SOURCE_DIR}
                   $<TARGET_FILE:inkcell-pland>)
  set_tests_properties(log_bounds_test PROPERTIES TIMEOUT 60 SKIP_RETURN_CODE 77)
  # The Kubernetes manifests (deploy/k8s): kubectl kustomize renders the base and every overlay;
  # kinds, apiVersions, required fields, images, ports and every daemon flag checked against
  # the binaries' --help. Skips without kubectl. Seconds.
  add_test(NAME k8s_manifests_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/k8s_manifests_test.sh ${PROJECT_SOURCE_DIR}
                   ${PROJECT_BINARY_DIR})
  set_tests_properties(k8s_manifests_test PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)
endif()

# The operator page in a real browser: the simulated cell with the job service on TLS and
# tokens, inkcell-hmi in front of it, playwright-core (npm, into the build tree) driving
# Debian's chromium headless; a ball reaching PASSED, an IN_DOUBT job refused to the MES role
# and resolved by an operator, a POST without the CSRF token refused. Screenshots in
# <build>/tests/hmi-screenshots. Skips (77) only without chromium. ≈ 30 s.
if(INKCELL_BUILD_TESTS)
  add_executable(hmi_cell_fixture hmi/hmi_cell_fixture.cc)
  target_link_libraries(hmi_cell_fixture PRIVATE inkcell_cell inkcell_job inkcell_sim
    inkcell_common gRPC::grpc++ nlohmann_json::nlohmann_json)
  add_dependencies(hmi_cell_fixture inkcell-scand inkcell-pland inkcell-motiond
                   inkcell-motiond-sim inkcell-inspectd inkcell-jobd inkcell-ecat-sim inkcell-hmi)
  add_test(NAME hmi_browser_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/hmi/hmi_browser_test.sh ${PROJECT_SOURCE_DIR}
                   ${PROJECT_BINARY_DIR} $<TARGET_FILE:hmi_cell_fixture>
                   $<TARGET_FILE:inkcell-hmi> ${CMAKE_CURRENT_BINARY_DIR}/hmi-screenshots)
  set_tests_properties(hmi_browser_test PROPERTIES TIMEOUT 180 SKIP_RETURN_CODE 77
                       LABELS "e2e;browser" COST 30)
  # Chromium abandons a navigation when the host's network interfaces change
  # (net::ERR_NETWORK_CHANGED: a fresh-clone CI run failed so while podman set up the container
  # test's network), so the browser never runs beside the tests that add interfaces.
  foreach(t hmi_browser_test container_test ecat_veth_test)
    if(TEST ${t})
      set_property(TEST ${t} APPEND PROPERTY RESOURCE_LOCK network_interfaces)
    endif()
  endforeach()
endif()

# The soak (issue 19): balls through the whole cell with seeded faults, under retention; the
# default run is 16 balls (INKCELL_SOAK_BALLS), every fault kind once; tools/soak.sh runs the
# long one.
inkcell_test(NAME soak_test SOURCES soak_test.cc
  LIBS inkcell_cell inkcell_sim inkcell_common gRPC::grpc++ nlohmann_json::nlohmann_json
  TIMEOUT 240 LABELS e2e COST 45)
if(TARGET soak_test)
  add_dependencies(soak_test inkcell-scand inkcell-pland inkcell-motiond inkcell-motiond-sim
                   inkcell-inspectd inkcell-jobd inkcell-ecat-sim)
endif()
