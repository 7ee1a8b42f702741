#include "common/recipe.h"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/test_util.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace inkcell {
namespace {

using ::testing::HasSubstr;

using test::Msg;

TEST(RecipeTest, DefaultIsTheSeedPaperSize5) {
  const Recipe r;
  EXPECT_TRUE(r.Validate().ok());
  EXPECT_EQ(r.name, "size5");
  EXPECT_DOUBLE_EQ(r.radius_min_mm, 109.07);
  EXPECT_DOUBLE_EQ(r.radius_max_mm, 111.46);
  EXPECT_DOUBLE_EQ(r.nominal_radius_mm(), 0.5 * (109.07 + 111.46));
}

TEST(RecipeTest, BuiltinsComeFromFibaCircumferences) {
  absl::StatusOr<Recipe> s5 = BuiltinRecipe("size5");
  absl::StatusOr<Recipe> s6 = BuiltinRecipe("size6");
  absl::StatusOr<Recipe> s7 = BuiltinRecipe("size7");
  ASSERT_TRUE(s5.ok() && s6.ok() && s7.ok());
  EXPECT_EQ(s5->name, "size5");
  EXPECT_DOUBLE_EQ(s5->radius_min_mm, Recipe{}.radius_min_mm);
  EXPECT_EQ(s6->name, "size6");
  EXPECT_NEAR(s6->radius_min_mm, 715.0 / (2 * std::numbers::pi), 1e-12);
  EXPECT_NEAR(s6->radius_max_mm, 730.0 / (2 * std::numbers::pi), 1e-12);
  EXPECT_EQ(s7->name, "size7");
  EXPECT_NEAR(s7->radius_min_mm, 749.0 / (2 * std::numbers::pi), 1e-12);
  EXPECT_NEAR(s7->radius_max_mm, 780.0 / (2 * std::numbers::pi), 1e-12);
  for (const Recipe* r : {&*s5, &*s6, &*s7}) EXPECT_TRUE(r->Validate().ok()) << r->name;
  EXPECT_LT(s5->nominal_radius_mm(), s6->nominal_radius_mm());
  EXPECT_LT(s6->nominal_radius_mm(), s7->nominal_radius_mm());
}

TEST(RecipeTest, UnknownBuiltinIsNotFound) {
  absl::StatusOr<Recipe> r = BuiltinRecipe("size8");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(Msg(r.status()), HasSubstr("'size8'"));
  EXPECT_THAT(Msg(r.status()), HasSubstr("size5, size6, size7"));
}

TEST(RecipeTest, ValidateNamesFieldAndValue) {
  auto check = [](Recipe r, absl::string_view substr) {
    const absl::Status s = r.Validate();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << substr;
    EXPECT_THAT(Msg(s), HasSubstr(std::string(substr)));
  };
  Recipe r;
  r.name = "";
  check(r, "'name' is empty");
  r = Recipe{};
  r.pen_diameter_mm = -3;
  check(r, "'pen_diameter_mm' must be within [0.1, 20] mm, got -3");
  r = Recipe{};
  r.ink_speed_mm_s = std::numeric_limits<double>::quiet_NaN();
  check(r, "'ink_speed_mm_s' must be within [1, 1000] mm/s, got nan");
  r = Recipe{};
  r.groove_depth_mm = 0;
  check(r, "'groove_depth_mm'");
  r = Recipe{};
  r.radius_min_mm = 112;
  check(r, "radius range is empty: radius_min_mm=112 radius_max_mm=111.46");
  r = Recipe{};
  r.radius_max_mm = 2000;
  check(r, "'radius_max_mm' must be within [10, 1000] mm, got 2000");
  r = Recipe{};
  r.groove_width_mm = 200;
  check(r, "'groove_width_mm' must be within [0.5, 30] mm, got 200");
  r = Recipe{};
  r.radius_min_mm = 20;
  r.groove_width_mm = 25;
  check(r, "recipe groove is not plausible: groove_width_mm=25");
  r = Recipe{};
  r.min_coverage = 1.5;
  check(r, "'min_coverage' must be within [0, 1], got 1.5");
  r = Recipe{};
  r.max_overflow = -0.1;
  check(r, "'max_overflow' must be within [0, 1], got -0.1");
}

TEST(RecipeTest, EveryValueHasALowerAndAnUpperBoundAndNaNOrInfinityIsRefused) {
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  struct Case {
    const char* field;
    double Recipe::*member;
    std::vector<double> bad;
  } cases[] = {
      {"radius_min_mm", &Recipe::radius_min_mm, {1, nan, -inf}},
      {"radius_max_mm", &Recipe::radius_max_mm, {1e6, inf, nan}},
      {"groove_width_mm", &Recipe::groove_width_mm, {0.01, nan, inf}},
      {"groove_depth_mm", &Recipe::groove_depth_mm, {0.001, nan, inf}},
      {"pen_diameter_mm", &Recipe::pen_diameter_mm, {1e-6, 1e6, inf, nan}},
      {"ink_speed_mm_s", &Recipe::ink_speed_mm_s, {1e-9, 0.5, 1e4, 1e300, inf, nan}},
      {"min_coverage", &Recipe::min_coverage, {-1e-9, 1.0001, inf, nan}},
      {"max_overflow", &Recipe::max_overflow, {-1, 2, inf, nan}},
      {"min_plan_coverage", &Recipe::min_plan_coverage, {0, 0.1, 1.01, inf, nan}},
  };
  for (const Case& c : cases) {
    for (double v : c.bad) {
      Recipe r;
      r.*c.member = v;
      const absl::Status s = r.Validate();
      EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << c.field << " = " << v;
      EXPECT_THAT(Msg(s), HasSubstr(c.field)) << v;
    }
  }
  // The bounds themselves are accepted.
  Recipe edge;
  edge.ink_speed_mm_s = kInkSpeedBounds.hi;
  edge.min_plan_coverage = kMinPlanCoverageBounds.lo;
  EXPECT_TRUE(edge.Validate().ok()) << edge.Validate();
  edge.ink_speed_mm_s = kInkSpeedBounds.lo;
  edge.min_plan_coverage = 1.0;
  EXPECT_TRUE(edge.Validate().ok()) << edge.Validate();
  // JSON cannot say NaN, but it can say 1e400 (infinity once parsed).
  EXPECT_EQ(RecipeFromJson(R"({"ink_speed_mm_s": 1e400})").status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(RecipeTest, RecipeNamesAreIdsNotPaths) {
  for (const char* name : {"../size5", "/etc/passwd", "a/b", ".hidden", "with space"}) {
    Recipe r;
    r.name = name;
    const absl::Status s = r.Validate();
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << name;
    EXPECT_THAT(Msg(s), HasSubstr("name")) << name;
  }
}

TEST(RecipeTest, JsonRoundTrip) {
  absl::StatusOr<Recipe> s7 = BuiltinRecipe("size7");
  ASSERT_TRUE(s7.ok());
  Recipe in = *s7;
  in.name = "custom";
  in.ink_speed_mm_s = 42.5;
  in.min_coverage = 0.9;
  absl::StatusOr<Recipe> out = RecipeFromJson(RecipeToJson(in));
  ASSERT_TRUE(out.ok()) << out.status();
  EXPECT_EQ(out->name, in.name);
  EXPECT_EQ(out->radius_min_mm, in.radius_min_mm);
  EXPECT_EQ(out->radius_max_mm, in.radius_max_mm);
  EXPECT_EQ(out->groove_width_mm, in.groove_width_mm);
  EXPECT_EQ(out->groove_depth_mm, in.groove_depth_mm);
  EXPECT_EQ(out->pen_diameter_mm, in.pen_diameter_mm);
  EXPECT_EQ(out->ink_speed_mm_s, in.ink_speed_mm_s);
  EXPECT_EQ(out->min_coverage, in.min_coverage);
  EXPECT_EQ(out->max_overflow, in.max_overflow);
}

TEST(RecipeTest, JsonMissingFieldsTakeSize5Defaults) {
  absl::StatusOr<Recipe> r = RecipeFromJson(R"({"name": "mine", "pen_diameter_mm": 2.5})");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->name, "mine");
  EXPECT_EQ(r->pen_diameter_mm, 2.5);
  EXPECT_EQ(r->radius_min_mm, Recipe{}.radius_min_mm);
  EXPECT_EQ(r->ink_speed_mm_s, Recipe{}.ink_speed_mm_s);
}

TEST(RecipeTest, JsonErrors) {
  for (const char* text : {"", "{", "[1, 2]", "42", "\"size5\""}) {
    absl::StatusOr<Recipe> r = RecipeFromJson(text);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << text;
    EXPECT_THAT(Msg(r.status()), HasSubstr("not a JSON object")) << text;
  }
  absl::StatusOr<Recipe> r = RecipeFromJson(R"({"radius_min_mm": "big"})");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Msg(r.status()), HasSubstr("wrong type"));
  r = RecipeFromJson(R"({"name": 5})");
  EXPECT_THAT(Msg(r.status()), HasSubstr("wrong type"));
  r = RecipeFromJson(R"({"min_coverage": 2})");
  EXPECT_THAT(Msg(r.status()), HasSubstr("'min_coverage' must be within [0, 1], got 2"));
}

TEST(RecipeTest, LoadBuiltinOrFile) {
  absl::StatusOr<Recipe> b = LoadRecipe("size6");
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_EQ(b->name, "size6");

  const std::string path = test::TempPath("recipe", "r.json");
  ASSERT_TRUE(WriteFileAtomic(path, R"({"name": "from_file", "groove_width_mm": 5})").ok());
  absl::StatusOr<Recipe> f = LoadRecipe(path);
  ASSERT_TRUE(f.ok()) << f.status();
  EXPECT_EQ(f->name, "from_file");
  EXPECT_EQ(f->groove_width_mm, 5.0);

  ASSERT_TRUE(WriteFileAtomic(path, R"({"groove_width_mm": -5})").ok());
  absl::StatusOr<Recipe> bad = LoadRecipe(path);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Msg(bad.status()), HasSubstr(path));
  EXPECT_THAT(Msg(bad.status()), HasSubstr("'groove_width_mm'"));

  ASSERT_TRUE(WriteFileAtomic(path, "not json").ok());
  bad = LoadRecipe(path);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Msg(bad.status()), HasSubstr(path));
  std::remove(path.c_str());

  absl::StatusOr<Recipe> missing = LoadRecipe(test::TempPath("recipe", "missing.json"));
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(Msg(missing.status()), HasSubstr("neither a built-in"));
  EXPECT_THAT(Msg(missing.status()), HasSubstr("missing.json"));
}

}  // namespace
}  // namespace inkcell
