# Inspection stage core: before/after images -> registration -> groove and ink masks -> coverage,
# overflow, pass/fail (DESIGN.md §7). Images are read and written through libpng, libjpeg and
# libtiff (image_codec_*.cc). OpenCV is used only inside registration.cc,
# inspection.cc (the occluder), segmentation*.cc (segmentation_internal.h is private to them),
# onnx_segmenter.cc; no public header includes it.
# Images, their files, the metrics, float images' filters and the network's window: what the
# renderer links, without OpenCV (its start costs a command ~12 ms).
# The image types and the scan's groove model (with the station camera's calibration): what the
# job service links to hand the inspection its grooves, without the image codecs.
add_library(inkcell_inspection_model
  image.cc
  groove_model.cc
)
target_link_libraries(inkcell_inspection_model PUBLIC inkcell_common)
add_library(inkcell_inspection_image
  image_io.cc
  image_codec_png.cc
  image_codec_jpeg.cc
  image_codec_tiff.cc
  metrics.cc
  float_image.cc
  onnx_window.cc
)
target_link_libraries(inkcell_inspection_image PUBLIC inkcell_inspection_model
                      PRIVATE PNG::PNG JPEG::JPEG TIFF::TIFF)
add_library(inkcell_inspection
  disc_morphology.cc
  groove_edge.cc
  registration.cc
  refusal.cc
  segmentation.cc
  segmentation_ball.cc
  segmentation_grooves.cc
  segmentation_ink.cc
  ink_channel.cc
  onnx_segmenter.cc
  inspection.cc
)
target_link_libraries(inkcell_inspection PUBLIC inkcell_inspection_image
                      PRIVATE opencv_core opencv_imgproc opencv_video opencv_features2d
                              opencv_calib3d opencv_dnn)
target_include_directories(inkcell_inspection SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})

inkcell_test(NAME inspection_test
  SOURCES image_io_test.cc image_codecs_test.cc disc_morphology_test.cc groove_edge_test.cc
          float_image_test.cc camera_model_opencv_test.cc
          metrics_test.cc
          inspection_test.cc onnx_segmenter_test.cc
  LIBS inkcell_inspection inkcell_render opencv_core opencv_imgproc opencv_imgcodecs opencv_calib3d PNG::PNG
       JPEG::JPEG TIFF::TIFF COST 13)
if(TARGET inspection_test)
  # The ONNX test builds its model with Debian's /usr/bin/python3 (python3-onnx).
  target_compile_definitions(inspection_test PRIVATE
    INKCELL_ONNX_BUILDER="${CMAKE_CURRENT_SOURCE_DIR}/testdata/make_test_segmenter.py")
endif()

# The looks of real stations, judged by the shipped segmenter (models/inspection/) and the
# classical path.
inkcell_test(NAME inspection_looks_test SOURCES inspection_looks_test.cc groove_model_test.cc
  LIBS inkcell_inspection inkcell_render COST 16)
if(TARGET inspection_looks_test)
  target_compile_definitions(inspection_looks_test PRIVATE
    INKCELL_SHIPPED_SEGMENTER="${PROJECT_SOURCE_DIR}/models/inspection/segmenter.onnx")
endif()
