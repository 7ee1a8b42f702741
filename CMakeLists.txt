cmake_minimum_required(VERSION 3.25)
# C is enabled because PCL's CMake config pulls in VTK, whose targets name MPI::MPI_C.
project(inkcell VERSION 0.1.0 LANGUAGES C CXX)

option(INKCELL_BUILD_TESTS "Build the unit and integration tests" ON)
option(INKCELL_BUILD_BENCHMARKS "Build the benchmarks (the scan benchmark needs PCL)" ON)
option(INKCELL_WERROR "Treat warnings as errors" OFF)
# A unity build compiles each target's sources in batches, so the heavy headers (gRPC, protobuf,
# GoogleTest, OpenCV) are parsed once per batch instead of once per file: about half the CPU time
# of a clean build. Files of one target must therefore not define the same internal names.
option(INKCELL_UNITY_BUILD "Compile each target's sources in batches of 8 (unity build)" ON)
# Fuzz build (clang, ASan + UBSan + libFuzzer): only fuzz/ and the libraries it links, not the
# product; see tools/fuzz.sh.
option(INKCELL_FUZZ "Build only the libFuzzer targets in fuzz/ (needs clang)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

add_compile_options(-Wall -Wextra)
if(INKCELL_UNITY_BUILD)
  set(CMAKE_UNITY_BUILD ON)
  set(CMAKE_UNITY_BUILD_BATCH_SIZE 8)
endif()
if(INKCELL_WERROR)
  add_compile_options(-Werror)
endif()

include(cmake/Dependencies.cmake)
include(cmake/InkcellHelpers.cmake)

if(INKCELL_FUZZ)
  add_subdirectory(fuzz)
  return()
endif()

if(INKCELL_BUILD_TESTS)
  enable_testing()
endif()

add_subdirectory(proto)
add_subdirectory(common)
add_subdirectory(common/metrics)
add_subdirectory(services/scan/core)
add_subdirectory(services/planning/core)
add_subdirectory(services/motion/core)
add_subdirectory(services/inspection/core)
add_subdirectory(services/motion/ethercat)
add_subdirectory(services/motion/execution)
add_subdirectory(services/job/core)
add_subdirectory(common/rpc)
add_subdirectory(services/scan/server)
add_subdirectory(services/planning/server)
add_subdirectory(services/job/server)
add_subdirectory(services/inspection/server)
add_subdirectory(services/motion/server)
add_subdirectory(services/hmi)
add_subdirectory(sim)
add_subdirectory(tools)
# The container images' health check (docker/Dockerfile, deploy/k8s/ exec probes).
add_subdirectory(docker/health-probe)
add_subdirectory(tests)
