# Benchmarks print numbers; tests never assert timings.
if(INKCELL_BUILD_BENCHMARKS AND PCL_FOUND)
  # The only translation unit that includes PCL headers.
  add_executable(inkcell-bench-scan scan_bench.cc)
  target_include_directories(inkcell-bench-scan SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_compile_definitions(inkcell-bench-scan PRIVATE ${PCL_DEFINITIONS})
  target_link_libraries(inkcell-bench-scan PRIVATE inkcell_scan inkcell_sim inkcell_cli_args
                        ${PCL_LIBRARIES})
endif()
