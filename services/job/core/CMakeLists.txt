# Job service core: job states and the durable job store (SQLite; PostgreSQL when libpqxx was
# found, cmake/Dependencies.cmake). No gRPC.
if(PQXX_FOUND)
  set(INKCELL_POSTGRES_STORE postgres_job_store.cc)
else()
  set(INKCELL_POSTGRES_STORE postgres_job_store_unavailable.cc)
endif()
add_library(inkcell_job job_state.cc job_store_rules.cc sqlite_job_store.cc
  ${INKCELL_POSTGRES_STORE} open_job_store.cc orchestrator.cc job_runner.cc
  notifying_job_store.cc job_recipe.cc scan_path.cc artifact_holds.cc)
target_include_directories(inkcell_job PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(inkcell_job PUBLIC inkcell_common absl::status absl::statusor absl::strings
  absl::time
  PRIVATE SQLite::SQLite3 nlohmann_json::nlohmann_json)
if(PQXX_FOUND)
  target_link_libraries(inkcell_job PRIVATE PkgConfig::PQXX)
endif()

# A throwaway PostgreSQL server for the tests (initdb + pg_ctl in a temp dir, Unix socket only).
if(INKCELL_BUILD_TESTS)
  add_library(inkcell_postgres_test_server STATIC postgres_test_server.cc)
  target_include_directories(inkcell_postgres_test_server PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(inkcell_postgres_test_server PUBLIC absl::status absl::statusor
    absl::strings GTest::gtest)
endif()

inkcell_test(NAME job_store_test SOURCES job_store_test.cc orchestrator_test.cc job_inputs_test.cc
  artifact_holds_test.cc
  LIBS inkcell_job inkcell_postgres_test_server SQLite::SQLite3)
