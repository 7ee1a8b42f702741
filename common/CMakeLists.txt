# common: cloud type + file IO, recipes, JSON conventions, status and file helpers.
# The point cloud readers and writer (cloud_io.h): entry points, shared values, one file a format.
set(INKCELL_CLOUD_IO_SOURCES
  cloud_io.cc
  cloud_io_detect.cc
  cloud_io_lzf.cc
  cloud_io_pcd.cc
  cloud_io_ply.cc
  cloud_io_values.cc
  cloud_io_write.cc
  cloud_io_xyz.cc
)
add_library(inkcell_common
  allocator_tuning.cc
  client_text.cc
  ${INKCELL_CLOUD_IO_SOURCES}
  atomic_dir.cc
  disk_space.cc
  euclidean_clusters.cc
  file_root.cc
  file_util.cc
  ids.cc
  kth_smallest.cc
  spatial_grid.cc
  spd_solve.cc
  json_util.cc
  raster.cc
  recipe.cc
  retention.cc
  sha256.cc
)
target_include_directories(inkcell_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(inkcell_common PUBLIC
  Eigen3::Eigen absl::status absl::statusor absl::strings absl::flat_hash_map absl::flat_hash_set absl::time nlohmann_json::nlohmann_json)

# The command line of every program: Abseil flags, parsed and explained (command_line.h).
add_library(inkcell_command_line command_line.cc)
target_link_libraries(inkcell_command_line PUBLIC inkcell_common absl::flags absl::flags_reflection
  absl::status absl::strings)

inkcell_test(NAME common_test
  SOURCES recipe_test.cc ids_test.cc json_util_test.cc file_util_test.cc file_root_test.cc
    atomic_dir_test.cc sha256_test.cc euclidean_clusters_test.cc spd_solve_test.cc
    kth_smallest_test.cc
  LIBS inkcell_common)

# --retention and --retention-period, and the janitor they start (retention_flags.h): linked by
# the daemons that keep artifacts.
add_library(inkcell_retention_flags retention_flags.cc)
target_link_libraries(inkcell_retention_flags PUBLIC inkcell_common inkcell_command_line
  absl::flags)

# Full disks: a small tmpfs the test mounts and fills (reported skipped where it cannot mount).
inkcell_test(NAME disk_full_test
  SOURCES disk_space_test.cc
  LIBS inkcell_common)
if(TARGET disk_full_test)  # no test targets with INKCELL_BUILD_TESTS=OFF (the image builder)
  set_tests_properties(disk_full_test PROPERTIES SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endif()

# The janitor against exact directory state (count, age, bytes, leases, holds, file groups).
inkcell_test(NAME retention_test
  SOURCES retention_test.cc
  LIBS inkcell_common)

# The neighbour grid against brute force, on its dense and its hashed layout.
inkcell_test(NAME spatial_grid_test
  SOURCES spatial_grid_test.cc
  LIBS inkcell_common)

inkcell_test(NAME command_line_test
  SOURCES command_line_test.cc
  LIBS inkcell_command_line)

inkcell_test(NAME cloud_io_test
  SOURCES cloud_io_test.cc
  LIBS inkcell_common liblzf::liblzf)

# The same tests (round trips + the malformed-input corpus) built with AddressSanitizer, so an
# out-of-bounds read on hostile input fails the normal ctest run. Only the IO sources are
# instrumented (with liblzf's sources compiled in); Abseil and GoogleTest are linked as usual.
inkcell_test(NAME cloud_io_asan_test
  SOURCES ${INKCELL_CLOUD_IO_SOURCES} file_util.cc client_text.cc cloud_io_test.cc
  LIBS Eigen3::Eigen absl::status absl::statusor absl::strings liblzf::embed)
# liblzf's own sources, compiled into the sanitized targets: third-party code, not held to our
# warnings (its lzfP.h trips -Wexpansion-to-defined).
set_source_files_properties(${liblzf_SOURCES} PROPERTIES COMPILE_OPTIONS "-w")

if(TARGET cloud_io_asan_test)
  target_include_directories(cloud_io_asan_test PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_options(cloud_io_asan_test PRIVATE -fsanitize=address -fno-omit-frame-pointer)
  target_link_options(cloud_io_asan_test PRIVATE -fsanitize=address)
endif()

inkcell_test(NAME raster_test
  SOURCES raster_test.cc
  LIBS inkcell_common PNG::PNG)

# The PNG codec in raster.cc, SHA-256 in sha256.cc, LZF in cloud_io_lzf.cc; no public header
# exposes libpng, OpenSSL or liblzf. The fuzz build compiles liblzf's decoder in, so it is
# instrumented with the rest.
if(INKCELL_FUZZ)
  target_link_libraries(inkcell_common PRIVATE PNG::PNG OpenSSL::Crypto liblzf::embed)
else()
  target_link_libraries(inkcell_common PRIVATE PNG::PNG OpenSSL::Crypto liblzf::liblzf)
endif()
