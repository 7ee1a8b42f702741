# Tools: the scan simulator library, the `inkcell` CLI and the benchmarks.
add_subdirectory(sim)
add_subdirectory(inkcell)
add_subdirectory(bench)
