# Job service core: job states and the durable job store (SQLite). No gRPC.
add_library(inkcell_job job_state.cc sqlite_job_store.cc orchestrator.cc job_runner.cc
  notifying_job_store.cc job_recipe.cc scan_path.cc)
target_include_directories(inkcell_job PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(inkcell_job PUBLIC inkcell_common absl::status absl::statusor absl::strings
  absl::time
  PRIVATE SQLite::SQLite3 nlohmann_json::nlohmann_json)

inkcell_test(NAME job_store_test SOURCES job_store_test.cc orchestrator_test.cc job_inputs_test.cc
  LIBS inkcell_job)
