# common/metrics: a Prometheus registry (text exposition format 0.0.4) and its HTTP endpoint
# (cpp-httplib, libcpp-httplib-dev). No gRPC here: the call interceptor is common/rpc's.
add_library(inkcell_metrics registry.cc http_exporter.cc)
target_include_directories(inkcell_metrics PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(inkcell_metrics PUBLIC absl::status absl::statusor absl::strings
                      Threads::Threads PRIVATE PkgConfig::HTTPLIB)

inkcell_test(NAME metrics_test SOURCES registry_test.cc LIBS inkcell_metrics PkgConfig::HTTPLIB)
