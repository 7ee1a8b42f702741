# The inspection renderer: synthetic before/after images of the simulator's ball with the true
# groove and ink masks (no OpenCV here), and the ink path from a plan or an execution's feedback.
add_library(inkcell_render renderer.cc execution_path.cc)
target_link_libraries(inkcell_render PUBLIC inkcell_inspection inkcell_sim inkcell_motion
                      inkcell_motion_feedback inkcell_common)

inkcell_test(NAME render_test SOURCES renderer_test.cc LIBS inkcell_render)
