# libFuzzer targets for every decoder of untrusted bytes (tools/fuzz.sh builds and runs them).
# Configured only with -DINKCELL_FUZZ=ON and clang: the whole fuzz build (these targets and the
# product libraries they link, nothing else) is compiled with ASan + UBSan and libFuzzer's
# coverage instrumentation; a UBSan finding aborts, so libFuzzer reports it like a crash.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "INKCELL_FUZZ needs clang (libFuzzer); e.g. CC=clang-16 CXX=clang++-16")
endif()

set(INKCELL_FUZZ_SANITIZE "address,undefined")
add_compile_options(-fsanitize=fuzzer-no-link,${INKCELL_FUZZ_SANITIZE} -fno-sanitize-recover=all
                    -fno-omit-frame-pointer -g)
add_link_options(-fsanitize=${INKCELL_FUZZ_SANITIZE})

# The product libraries, instrumented. Only the targets the fuzzers link get built.
add_subdirectory(${PROJECT_SOURCE_DIR}/common ${CMAKE_BINARY_DIR}/common)
add_subdirectory(${PROJECT_SOURCE_DIR}/services/motion/ethercat ${CMAKE_BINARY_DIR}/ethercat)

# The image codec without the rest of the inspection stage (registration, ONNX, ...).
add_library(inkcell_fuzz_image_io STATIC
  ${PROJECT_SOURCE_DIR}/services/inspection/core/image.cc
  ${PROJECT_SOURCE_DIR}/services/inspection/core/image_io.cc
  ${PROJECT_SOURCE_DIR}/services/inspection/core/image_codec_png.cc
  ${PROJECT_SOURCE_DIR}/services/inspection/core/image_codec_jpeg.cc
  ${PROJECT_SOURCE_DIR}/services/inspection/core/image_codec_tiff.cc)
target_link_libraries(inkcell_fuzz_image_io PUBLIC inkcell_common
                      PRIVATE PNG::PNG JPEG::JPEG TIFF::TIFF)

# cell.json and traj.csv without the rest of the motion stage: the motion library links the whole
# planning stage, minutes more to build instrumented for two readers that use neither.
add_library(inkcell_fuzz_motion_io STATIC
  ${PROJECT_SOURCE_DIR}/services/motion/core/cell.cc
  ${PROJECT_SOURCE_DIR}/services/motion/core/collision_model.cc
  ${PROJECT_SOURCE_DIR}/services/motion/core/trajectory.cc)
target_link_libraries(inkcell_fuzz_motion_io PUBLIC inkcell_common)

# plan.json's reader without the planner (plan_artifact.cc; its writer is plan_artifact_write.cc).
add_library(inkcell_fuzz_plan_reader STATIC
  ${PROJECT_SOURCE_DIR}/services/planning/core/plan_artifact.cc)
target_link_libraries(inkcell_fuzz_plan_reader PUBLIC inkcell_common)

# The groove and camera models' readers without the rest of the inspection stage.
add_library(inkcell_fuzz_groove_model STATIC
  ${PROJECT_SOURCE_DIR}/services/inspection/core/groove_model.cc
  ${PROJECT_SOURCE_DIR}/services/inspection/core/image.cc)
target_link_libraries(inkcell_fuzz_groove_model PUBLIC inkcell_common)

add_custom_target(inkcell_fuzzers)
function(inkcell_fuzzer name)
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  # The product is -Werror under gcc (the main build); clang's extra warnings in the libraries
  # are reported, not fatal, here. The fuzzers themselves stay clang-clean.
  target_compile_options(${name} PRIVATE -Werror)
  add_dependencies(inkcell_fuzzers ${name})
endfunction()

inkcell_fuzzer(cloud_io_fuzzer inkcell_common)
inkcell_fuzzer(image_header_fuzzer inkcell_fuzz_image_io)
inkcell_fuzzer(image_decode_fuzzer inkcell_fuzz_image_io)
inkcell_fuzzer(ethercat_frame_fuzzer inkcell_ethercat_wire)
inkcell_fuzzer(ethercat_mailbox_fuzzer inkcell_ethercat_wire)
inkcell_fuzzer(sii_fuzzer inkcell_ethercat_wire)
inkcell_fuzzer(esi_fuzzer inkcell_ethercat_esi)
inkcell_fuzzer(recipe_fuzzer inkcell_common)
inkcell_fuzzer(cell_fuzzer inkcell_fuzz_motion_io)
inkcell_fuzzer(plan_fuzzer inkcell_fuzz_plan_reader)
inkcell_fuzzer(trajectory_fuzzer inkcell_fuzz_motion_io)
inkcell_fuzzer(groove_model_fuzzer inkcell_fuzz_groove_model)

# Writes the seed corpus (fuzz/corpus/<target>/) with the product's own encoders and writers:
#   build-fuzz/fuzz_make_corpus fuzz/corpus
add_executable(fuzz_make_corpus make_corpus.cc)
target_link_libraries(fuzz_make_corpus PRIVATE inkcell_fuzz_image_io inkcell_ethercat_wire
                      inkcell_fuzz_motion_io)
