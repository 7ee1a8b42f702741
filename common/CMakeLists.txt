# common: cloud type + file IO, recipes, JSON conventions, status and file helpers.
add_library(inkcell_common
  cloud_io.cc
  file_util.cc
  json_util.cc
  recipe.cc
)
target_include_directories(inkcell_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(inkcell_common PUBLIC
  Eigen3::Eigen absl::status absl::statusor absl::strings nlohmann_json::nlohmann_json)

inkcell_test(NAME common_test
  SOURCES recipe_test.cc json_util_test.cc file_util_test.cc
  LIBS inkcell_common)
