# The simulators: scans with ground truth, the renderer, the EtherCAT slave chain, the simulated
# cell and camera. Linked by tests, the demo and tools, never by a production daemon.
add_subdirectory(scan)
add_subdirectory(ecat)
add_subdirectory(render)
add_subdirectory(cell)
