# common/rpc: the bootstrap every inkcell daemon uses (flags, TLS/tokens, health, reflection,
# limits, keepalive, graceful shutdown, bounded worker pool and unary offload, daemon main, JSON
# logs, Status conversion) and the matching client helpers. gRPC headers are allowed here and
# nowhere under */core.
add_library(inkcell_rpc
  auth.cc
  call_metadata.cc
  client.cc
  log.cc
  metrics_interceptor.cc
  offload_unary.cc
  server.cc
  server_options.cc
  status.cc
  stream_limits.cc
  worker_pool.cc
)
target_include_directories(inkcell_rpc PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(inkcell_rpc
  PUBLIC inkcell_common inkcell_command_line inkcell_metrics gRPC::grpc++ absl::status absl::statusor absl::strings
         absl::flat_hash_map absl::str_format Threads::Threads
  # Linked, not just found: without it reflection is silently absent.
  PRIVATE gRPC::grpc++_reflection)
# The daemon main and the daemons' own flags (--listen, --tls-cert, ...): only the daemons link it,
# so a client of inkcell_rpc (the health probe) may define flags of the same names for itself.
add_library(inkcell_daemon daemon_main.cc flags.cc)
target_link_libraries(inkcell_daemon PUBLIC inkcell_rpc inkcell_retention_flags)

inkcell_test(NAME rpc_test SOURCES rpc_test.cc LIBS inkcell_rpc)
# The daemon main: exit statuses, --help, SIGTERM → clean return.
inkcell_test(NAME daemon_main_test SOURCES daemon_main_test.cc LIBS inkcell_daemon)
# OffloadUnary over real gRPC on loopback: deadline, cancel, full pool, a throwing task.
inkcell_test(NAME offload_unary_test SOURCES offload_unary_test.cc
  LIBS inkcell_rpc inkcell_proto gRPC::grpc++)
