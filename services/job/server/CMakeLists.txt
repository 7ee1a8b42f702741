#Job service : the gRPC adapter over services / job / core(no algorithm here) and inkcell - jobd.
add_library(inkcell_job_server job_service.cc grpc_stage_runner.cc camera.cc peer_health.cc
                               job_metrics.cc refusal_audit.cc logging_job_store.cc)
    target_link_libraries(inkcell_job_server PUBLIC inkcell_job inkcell_proto inkcell_rpc inkcell_inspection_model
                              inkcell_common nlohmann_json::nlohmann_json)

add_executable(inkcell-jobd ../main.cc)
target_link_libraries(inkcell-jobd PRIVATE inkcell_daemon inkcell_job_server inkcell_retention_flags)
