# inkcell-health-probe: the grpc.health.v1 check the container images run as their health check
# and Kubernetes as its exec probes (docker/Dockerfile, deploy/k8s/).
add_executable(inkcell-health-probe health_probe.cc)
target_link_libraries(inkcell-health-probe PRIVATE inkcell_rpc inkcell_command_line)
