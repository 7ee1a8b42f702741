# Benchmarks print numbers; tests never assert timings.
if(INKCELL_BUILD_BENCHMARKS AND PCL_FOUND)
  # The only translation unit that includes PCL headers.
  add_executable(inkcell-bench-scan scan_bench.cc)
  target_include_directories(inkcell-bench-scan SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
  target_compile_definitions(inkcell-bench-scan PRIVATE ${PCL_DEFINITIONS})
  target_link_libraries(inkcell-bench-scan PRIVATE inkcell_scan inkcell_sim inkcell_command_line
                        ${PCL_LIBRARIES})
endif()

# The inspection benchmark: a rendered 2592 × 1944 pair, median time per step on one core.
if(INKCELL_BUILD_BENCHMARKS)
  add_executable(inspect_bench inspect_bench.cc)
  target_include_directories(inspect_bench SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(inspect_bench PRIVATE inkcell_inspection inkcell_render inkcell_command_line
                        opencv_core opencv_imgproc opencv_imgcodecs)
  target_compile_definitions(inspect_bench PRIVATE
    INKCELL_SHIPPED_SEGMENTER="${PROJECT_SOURCE_DIR}/models/inspection/segmenter.onnx")
endif()

# The job service under many concurrent readers (GetJob/ListJobs over gRPC on loopback).
if(INKCELL_BUILD_BENCHMARKS)
  add_executable(inkcell-bench-job job_bench.cc)
  target_link_libraries(inkcell-bench-job PRIVATE inkcell_job_server inkcell_command_line)
endif()

# The EtherCAT cyclic loop at 1 ms against the slave simulator (veth when root): period jitter.
if(INKCELL_BUILD_BENCHMARKS)
  add_executable(ecat_cycle_bench ecat_cycle_bench.cc)
  target_link_libraries(ecat_cycle_bench PRIVATE inkcell_ethercat inkcell_ecat_sim
                      inkcell_command_line)
  target_compile_definitions(ecat_cycle_bench PRIVATE
                             INKCELL_ECAT_SIM="$<TARGET_FILE:inkcell-ecat-sim>")
  add_dependencies(ecat_cycle_bench inkcell-ecat-sim)
endif()

# Where the motion planner's paths start and end on the simulated cell's balls, and what the park
# moves from a park pose cost (times, clearance); --search finds the pose that minimises them.
if(INKCELL_BUILD_BENCHMARKS)
  add_executable(park_pose_bench park_pose_bench.cc)
  target_link_libraries(park_pose_bench PRIVATE inkcell_motion inkcell_planning inkcell_scan
                      inkcell_sim inkcell_command_line)
endif()
