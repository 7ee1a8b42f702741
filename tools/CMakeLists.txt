# Tools: the `inkcell` CLI and the benchmarks (the simulators they use are in sim/).
add_subdirectory(inkcell)
add_subdirectory(bench)
