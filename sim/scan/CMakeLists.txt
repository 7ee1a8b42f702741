add_library(inkcell_sim scan_simulator.cc seam_layout.cc path_truth.cc)
target_link_libraries(inkcell_sim PUBLIC inkcell_common)

inkcell_test(NAME sim_test SOURCES scan_simulator_test.cc LIBS inkcell_sim GTest::gmock)
