# inkcell-hmi: the operator page (cpp-httplib over OpenSSL), a client of the job and motion
# services' gRPC API.
add_library(inkcell_hmi hmi_server.cc page.cc)
target_include_directories(inkcell_hmi PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(inkcell_hmi PUBLIC inkcell_rpc inkcell_proto inkcell_common
  nlohmann_json::nlohmann_json PkgConfig::HTTPLIB OpenSSL::Crypto)

add_executable(inkcell-hmi main.cc)
target_link_libraries(inkcell-hmi PRIVATE inkcell_hmi inkcell_command_line absl::flags)
