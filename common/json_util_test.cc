#include "common/json_util.h"

#include <cmath>
#include <limits>
#include <string>

#include "common/test_util.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace inkcell {
namespace {

using nlohmann::json;
using ::testing::HasSubstr;

using test::Msg;

Eigen::Isometry3d SomePose() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  T.translation() = Eigen::Vector3d(10.5, -20.25, 300.0);
  return T;
}

TEST(JsonUtilTest, VectorRoundTrip) {
  const Eigen::Vector3d v(1.5, -2.0, 1e-9);
  const json j = ToJson(v);
  EXPECT_EQ(j, json::parse("[1.5, -2.0, 1e-9]"));
  absl::StatusOr<Eigen::Vector3d> back = Vector3FromJson(json::parse(j.dump()), "v");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(*back, v);
}

TEST(JsonUtilTest, VectorErrorsNameTheField) {
  absl::StatusOr<Eigen::Vector3d> r = Vector3FromJson(json::object(), "centre");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Msg(r.status()), HasSubstr("'centre' must be [x, y, z]"));
  EXPECT_THAT(Msg(Vector3FromJson(json::parse("[1, 2]"), "centre").status()),
              HasSubstr("'centre' must be [x, y, z]"));
  EXPECT_THAT(Msg(Vector3FromJson(json::parse("[1, \"2\", 3]"), "centre").status()),
              HasSubstr("'centre'[1] must be a finite number"));
  json nan = json::array({1.0, 2.0, std::numeric_limits<double>::quiet_NaN()});
  EXPECT_THAT(Msg(Vector3FromJson(nan, "centre").status()),
              HasSubstr("'centre'[2] must be a finite number"));
}

TEST(JsonUtilTest, IsometryIsRowMajorWithTranslationInLastColumn) {
  const Eigen::Isometry3d T = SomePose();
  const json j = ToJson(T);
  ASSERT_EQ(j.size(), 4u);
  for (int r = 0; r < 4; ++r) {
    ASSERT_EQ(j[r].size(), 4u);
    for (int c = 0; c < 4; ++c) EXPECT_EQ(j[r][c].get<double>(), T.matrix()(r, c));
  }
  EXPECT_EQ(j[0][3].get<double>(), 10.5);
  EXPECT_EQ(j[2][3].get<double>(), 300.0);
  EXPECT_EQ(j[3], json::parse("[0.0, 0.0, 0.0, 1.0]"));
}

TEST(JsonUtilTest, IsometryRoundTripThroughText) {
  const Eigen::Isometry3d T = SomePose();
  absl::StatusOr<Eigen::Isometry3d> back = IsometryFromJson(json::parse(ToJson(T).dump()), "T_W_B");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->matrix(), T.matrix());  // nlohmann prints doubles round-trip exact
}

TEST(JsonUtilTest, IsometryShapeErrors) {
  EXPECT_THAT(Msg(IsometryFromJson(json::parse("[[1,0,0,0],[0,1,0,0],[0,0,1,0]]"), "T").status()),
              HasSubstr("'T' must be a 4x4 row-major matrix"));
  EXPECT_THAT(
      Msg(IsometryFromJson(json::parse("[[1,0,0,0],[0,1,0],[0,0,1,0],[0,0,0,1]]"), "T").status()),
      HasSubstr("'T' row 1 must have 4 numbers"));
  EXPECT_THAT(Msg(IsometryFromJson(json::parse("[[1,0,0,0],[0,1,0,0],[0,0,true,0],[0,0,0,1]]"), "T")
                      .status()),
              HasSubstr("'T'[2][2] must be a finite number"));
  json inf = ToJson(Eigen::Isometry3d::Identity());
  inf[0][3] = std::numeric_limits<double>::infinity();
  EXPECT_THAT(Msg(IsometryFromJson(inf, "T").status()), HasSubstr("'T'[0][3] must be a finite"));
}

TEST(JsonUtilTest, IsometryRotationChecks) {
  json scaled = ToJson(Eigen::Isometry3d::Identity());
  scaled[0][0] = 2.0;
  absl::StatusOr<Eigen::Isometry3d> r = IsometryFromJson(scaled, "T_W_B");
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Msg(r.status()), HasSubstr("'T_W_B' rotation part is not a proper rotation"));

  json mirror = ToJson(Eigen::Isometry3d::Identity());
  mirror[2][2] = -1.0;  // orthonormal but det = -1
  EXPECT_THAT(Msg(IsometryFromJson(mirror, "T").status()), HasSubstr("not a proper rotation"));

  json bottom = ToJson(Eigen::Isometry3d::Identity());
  bottom[3][0] = 0.5;
  EXPECT_THAT(Msg(IsometryFromJson(bottom, "T").status()),
              HasSubstr("'T' last row must be [0, 0, 0, 1]"));

  // Inside the 1e-6 tolerance (rounding from a 9-digit export) is accepted, outside is not.
  json near = ToJson(Eigen::Isometry3d::Identity());
  near[0][1] = 1e-8;
  EXPECT_TRUE(IsometryFromJson(near, "T").ok());
  near[0][1] = 1e-3;
  EXPECT_FALSE(IsometryFromJson(near, "T").ok());
}

TEST(JsonUtilTest, OnlyKeysNamesTheFirstUnknownOne) {
  const json j = json::parse(R"({"fx": 1, "fov": 30, "cx": 2})");
  EXPECT_TRUE(JsonOnlyKeys(j, {"fx", "fov", "cx", "cy"}, "").ok());  // a key may be absent
  absl::Status s = JsonOnlyKeys(j, {"fx", "cx"}, "");
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(Msg(s), HasSubstr("unknown key 'fov'"));
  EXPECT_THAT(Msg(JsonOnlyKeys(j, {"fx", "cx"}, "camera")), HasSubstr("unknown key 'camera.fov'"));
  EXPECT_TRUE(JsonOnlyKeys(json::array({1, 2}), {}, "").ok());  // not an object: the readers say
}

}  // namespace
}  // namespace inkcell
