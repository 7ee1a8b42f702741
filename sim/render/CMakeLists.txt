# The inspection renderer: synthetic before/after images of the simulator's ball with the true
# groove and ink masks, and the ink path from a plan or an execution's feedback. OpenCV only in
# sensor_effects.cc (blur kernels).
add_library(inkcell_render renderer.cc sensor_effects.cc looks.cc segmenter_data.cc
            execution_path.cc)
target_link_libraries(inkcell_render PUBLIC inkcell_inspection_image inkcell_sim
                      inkcell_motion_model inkcell_motion_feedback inkcell_common
                      PRIVATE opencv_core opencv_imgproc)
target_include_directories(inkcell_render SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})

inkcell_test(NAME render_test SOURCES renderer_test.cc LIBS inkcell_render)
