# The inspection renderer: synthetic before/after images of the simulator's ball with the true
# groove and ink masks, and the ink path from a plan or an execution's feedback. No OpenCV: its
# blurs are inspection/core/float_image.h, so `inkcell render` starts without loading it.
add_library(inkcell_render renderer.cc sensor_effects.cc looks.cc segmenter_data.cc
            execution_path.cc)
target_link_libraries(inkcell_render PUBLIC inkcell_inspection_image inkcell_sim
                      inkcell_motion_model inkcell_motion_feedback inkcell_common)

inkcell_test(NAME render_test SOURCES renderer_test.cc LIBS inkcell_render)
