# Tools: the scan simulator library, the `inkcell` CLI and the benchmarks.
add_subdirectory(sim)
add_subdirectory(ecat_sim)
add_subdirectory(render)
add_subdirectory(cell)
add_subdirectory(inkcell)
add_subdirectory(bench)
