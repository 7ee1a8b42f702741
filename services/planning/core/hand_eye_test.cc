#include "services/planning/core/hand_eye.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "Eigen/Geometry"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "common/file_util.h"
#include "common/random.h"
#include "common/test_util.h"
#include "gtest/gtest.h"

namespace inkcell::planning {
namespace {

using test::Contains;

Eigen::Vector3d RandomUnit(Rng& rng) {
  return Eigen::Vector3d(rng.Gaussian(), rng.Gaussian(), rng.Gaussian()).normalized();
}

// A random rigid transform: any rotation, translation within ±600 mm.
Eigen::Isometry3d RandomTransform(Rng& rng) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(rng.Uniform(0, std::numbers::pi), RandomUnit(rng)).matrix();
  t.translation() =
      Eigen::Vector3d(rng.Uniform(-600, 600), rng.Uniform(-600, 600), rng.Uniform(-600, 600));
  return t;
}

// `count` pairs: scanner points in a 300 mm box 400 mm in front of the scanner, mapped by
// `truth` into W, plus Gaussian noise of σ = `sigma_mm` per axis on the robot side.
std::vector<PointPair> MakePairs(const Eigen::Isometry3d& truth, int count, double sigma_mm,
                                 Rng& rng) {
  std::vector<PointPair> pairs;
  for (int i = 0; i < count; ++i) {
    const Eigen::Vector3d p_s(rng.Uniform(-150, 150), rng.Uniform(-150, 150),
                              400 + rng.Uniform(-150, 150));
    const Eigen::Vector3d noise(rng.Gaussian(), rng.Gaussian(), rng.Gaussian());
    pairs.push_back({p_s, truth * p_s + sigma_mm * noise});
  }
  return pairs;
}

double RotationErrorDeg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180.0 / std::numbers::pi;
}

// Largest distance between where `a` and `b` put the scanner points of `pairs`, mm.
double MaxPointError(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b,
                     const std::vector<PointPair>& pairs) {
  double worst = 0;
  for (const PointPair& p : pairs) worst = std::max(worst, (a * p.p_s - b * p.p_s).norm());
  return worst;
}

TEST(HandEyeTest, RecoversRandomTransformsFromTenNoisyPairs) {
  double worst_rms = 0, worst_rot = 0;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    Rng rng(seed);
    const Eigen::Isometry3d truth = RandomTransform(rng);
    const std::vector<PointPair> pairs = MakePairs(truth, 10, 0.05, rng);
    absl::StatusOr<HandEyeResult> r = CalibrateHandEye(pairs, HandEyeOptions());
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_TRUE(r->rejected.empty()) << "seed " << seed;
    EXPECT_LE(r->rms_mm, 0.1) << "seed " << seed;
    EXPECT_LT(RotationErrorDeg(r->T_W_S, truth), 0.05) << "seed " << seed;
    EXPECT_LT(MaxPointError(r->T_W_S, truth, pairs), 0.1) << "seed " << seed;
    EXPECT_NEAR(r->T_W_S.linear().determinant(), 1.0, 1e-12);
    ASSERT_EQ(r->residual_mm.size(), pairs.size());
    double sum = 0;
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      EXPECT_NEAR(r->residual_mm[i], (r->T_W_S * pairs[i].p_s - pairs[i].p_w).norm(), 1e-12);
      sum += r->residual_mm[i] * r->residual_mm[i];
    }
    EXPECT_NEAR(r->rms_mm, std::sqrt(sum / pairs.size()), 1e-12);
    worst_rms = std::max(worst_rms, r->rms_mm);
    worst_rot = std::max(worst_rot, RotationErrorDeg(r->T_W_S, truth));
  }
  RecordProperty("worst_rms_mm", absl::StrCat(worst_rms));
  RecordProperty("worst_rotation_error_deg", absl::StrCat(worst_rot));
}

TEST(HandEyeTest, ExactPairsGiveExactTransform) {
  Rng rng(3);
  const Eigen::Isometry3d truth = RandomTransform(rng);
  const std::vector<PointPair> pairs = MakePairs(truth, 3, 0.0, rng);
  absl::StatusOr<HandEyeResult> r = CalibrateHandEye(pairs, HandEyeOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_LT(r->rms_mm, 1e-9);
  EXPECT_LT(RotationErrorDeg(r->T_W_S, truth), 1e-9);
  EXPECT_LT((r->T_W_S.translation() - truth.translation()).norm(), 1e-9);
}

TEST(HandEyeTest, DetectsOneCorruptedPair) {
  for (std::uint64_t seed = 100; seed < 120; ++seed) {
    Rng rng(seed);
    const Eigen::Isometry3d truth = RandomTransform(rng);
    std::vector<PointPair> pairs = MakePairs(truth, 10, 0.05, rng);
    const int bad = static_cast<int>(rng.Index(pairs.size()));
    pairs[bad].p_w += 5.0 * RandomUnit(rng);  // mis-touched point
    absl::StatusOr<HandEyeResult> r = CalibrateHandEye(pairs, HandEyeOptions());
    ASSERT_TRUE(r.ok()) << r.status();
    ASSERT_EQ(r->rejected, std::vector<int>{bad}) << "seed " << seed;
    // The RMS over the 9 kept pairs measures the data noise (expected √(3·(1 − 6/27))·σ =
    // 0.076 mm); the transform itself is checked against the truth.
    EXPECT_LE(r->rms_mm, 0.12) << "seed " << seed;
    EXPECT_LT(MaxPointError(r->T_W_S, truth, pairs), 0.15) << "seed " << seed;
    EXPECT_LT(RotationErrorDeg(r->T_W_S, truth), 0.05) << "seed " << seed;
    EXPECT_NEAR(r->residual_mm[bad], 5.0, 0.3) << "seed " << seed;
  }
}

TEST(HandEyeTest, DetectsTwoCorruptedPairs) {
  Rng rng(7);
  const Eigen::Isometry3d truth = RandomTransform(rng);
  std::vector<PointPair> pairs = MakePairs(truth, 12, 0.05, rng);
  pairs[2].p_w += Eigen::Vector3d(3, 0, 0);
  pairs[9].p_s += Eigen::Vector3d(0, -8, 4);  // a scanner-side error
  absl::StatusOr<HandEyeResult> r = CalibrateHandEye(pairs, HandEyeOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->rejected, (std::vector<int>{2, 9}));
  EXPECT_LE(r->rms_mm, 0.1);
  EXPECT_LT(RotationErrorDeg(r->T_W_S, truth), 0.05);
}

TEST(HandEyeTest, SmallDisagreementsBelowTheFloorAreKept) {
  Rng rng(8);
  const Eigen::Isometry3d truth = RandomTransform(rng);
  std::vector<PointPair> pairs = MakePairs(truth, 10, 0.0, rng);
  pairs[4].p_w += Eigen::Vector3d(0, 0, 0.3);  // 0.3 mm < outlier_floor_mm = 0.5
  absl::StatusOr<HandEyeResult> r = CalibrateHandEye(pairs, HandEyeOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->rejected.empty());
  HandEyeOptions strict;
  strict.outlier_floor_mm = 0.1;
  r = CalibrateHandEye(pairs, strict);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->rejected, std::vector<int>{4});
  EXPECT_LT(r->rms_mm, 1e-9);
}

TEST(HandEyeTest, NeverRejectsBelowFourPairs) {
  Rng rng(9);
  const Eigen::Isometry3d truth = RandomTransform(rng);
  std::vector<PointPair> pairs = MakePairs(truth, 4, 0.0, rng);
  pairs[1].p_w += Eigen::Vector3d(10, 0, 0);
  absl::StatusOr<HandEyeResult> r = CalibrateHandEye(pairs, HandEyeOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_LE(r->rejected.size(), 1u);  // 4 pairs: at most one rejection, leaving 3
  pairs.resize(3);
  r = CalibrateHandEye(pairs, HandEyeOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->rejected.empty());
  EXPECT_GT(r->rms_mm, 1.0);  // the error is visible in the residuals
}

TEST(HandEyeTest, CoplanarPointsGiveAProperRotation) {
  // Coplanar points leave the third SVD direction free; the result must still be a rotation.
  Rng rng(10);
  const Eigen::Isometry3d truth = RandomTransform(rng);
  std::vector<PointPair> pairs;
  for (int i = 0; i < 6; ++i) {
    const Eigen::Vector3d p_s(rng.Uniform(-100, 100), rng.Uniform(-100, 100), 350.0);
    pairs.push_back({p_s, truth * p_s});
  }
  absl::StatusOr<HandEyeResult> r = CalibrateHandEye(pairs, HandEyeOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_NEAR(r->T_W_S.linear().determinant(), 1.0, 1e-12);
  EXPECT_LT(RotationErrorDeg(r->T_W_S, truth), 1e-6);
}

TEST(HandEyeTest, ReflectedDataStillGiveARotation) {
  Rng rng(12);
  const Eigen::Isometry3d truth = RandomTransform(rng);
  std::vector<PointPair> pairs = MakePairs(truth, 8, 0.0, rng);
  for (PointPair& p : pairs) p.p_w.x() = -p.p_w.x();  // a left-handed robot frame
  HandEyeOptions keep_all;
  keep_all.outlier_floor_mm = 1e6;
  absl::StatusOr<HandEyeResult> r = CalibrateHandEye(pairs, keep_all);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_NEAR(r->T_W_S.linear().determinant(), 1.0, 1e-12);
  EXPECT_GT(r->rms_mm, 1.0);  // no rotation explains a reflection
}

TEST(HandEyeTest, RejectsDegenerateConfigurations) {
  Rng rng(13);
  const Eigen::Isometry3d truth = RandomTransform(rng);
  const Eigen::Vector3d dir = RandomUnit(rng);
  std::vector<PointPair> collinear;
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector3d p_s = Eigen::Vector3d(10, 20, 400) + (i * 25.0) * dir;
    const Eigen::Vector3d noise(rng.Gaussian(), rng.Gaussian(), rng.Gaussian());
    collinear.push_back({p_s, truth * p_s + 0.05 * noise});
  }
  absl::StatusOr<HandEyeResult> r = CalibrateHandEye(collinear, HandEyeOptions());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(r.status().message(), "degenerate (collinear) calibration points"))
      << r.status();

  std::vector<PointPair> coincident(5,
                                    PointPair{Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(4, 5, 6)});
  r = CalibrateHandEye(coincident, HandEyeOptions());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(r.status().message(), "degenerate")) << r.status();

  // Spread in S but collinear in W (bad data): also degenerate.
  std::vector<PointPair> w_line = MakePairs(truth, 6, 0.0, rng);
  for (std::size_t i = 0; i < w_line.size(); ++i) w_line[i].p_w = (10.0 * i) * dir;
  r = CalibrateHandEye(w_line, HandEyeOptions());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(r.status().message(), "frame W")) << r.status();
}

TEST(HandEyeTest, RejectsTooFewOrNonFinitePairsAndBadOptions) {
  Rng rng(14);
  const Eigen::Isometry3d truth = RandomTransform(rng);
  std::vector<PointPair> pairs = MakePairs(truth, 2, 0.0, rng);
  EXPECT_EQ(CalibrateHandEye(pairs, HandEyeOptions()).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(CalibrateHandEye({}, HandEyeOptions()).status().code(),
            absl::StatusCode::kInvalidArgument);

  pairs = MakePairs(truth, 5, 0.0, rng);
  pairs[3].p_s.y() = std::numeric_limits<double>::quiet_NaN();
  absl::StatusOr<HandEyeResult> r = CalibrateHandEye(pairs, HandEyeOptions());
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(r.status().message(), "pair 3")) << r.status();

  pairs = MakePairs(truth, 5, 0.0, rng);
  HandEyeOptions bad;
  bad.outlier_sigmas = 0;
  r = CalibrateHandEye(pairs, bad);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(r.status().message(), "outlier_sigmas")) << r.status();
  bad = {};
  bad.outlier_floor_mm = -1;
  EXPECT_TRUE(Contains(bad.Validate().message(), "outlier_floor_mm"));
  bad.outlier_floor_mm = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(bad.Validate().ok());
  EXPECT_TRUE(HandEyeOptions().Validate().ok());
}

TEST(HandEyeTest, Deterministic) {
  auto run = [] {
    Rng rng(42);
    const Eigen::Isometry3d truth = RandomTransform(rng);
    std::vector<PointPair> pairs = MakePairs(truth, 10, 0.05, rng);
    pairs[5].p_w += Eigen::Vector3d(0, 5, 0);
    return CalibrateHandEye(pairs, HandEyeOptions());
  };
  absl::StatusOr<HandEyeResult> a = run(), b = run();
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->T_W_S.matrix(), b->T_W_S.matrix());
  EXPECT_EQ(a->residual_mm, b->residual_mm);
  EXPECT_EQ(a->rejected, b->rejected);
  EXPECT_EQ(a->rejected, std::vector<int>{5});
}

// ---------------------------------------------------------------------------------------------
// CSV

TEST(PointPairsCsvTest, ParsesValidFile) {
  const std::string text =
      "\xEF\xBB\xBF# hand-eye pairs, mm\r\n"
      "  x_s , y_s,z_s ,x_w,y_w,  z_w  \r\n"
      "\n"
      "1,2,3,4,5,6\r\n"
      "   # indented comment\n"
      " -1.5e1 , 0.25, +7, 100, -200.125, 3e2  # trailing comment\n"
      "7,8,9,10,11,12";  // no final newline
  absl::StatusOr<std::vector<PointPair>> pairs = ParsePointPairsCsv(text, "pairs.csv");
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  ASSERT_EQ(pairs->size(), 3u);
  EXPECT_EQ((*pairs)[0].p_s, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ((*pairs)[0].p_w, Eigen::Vector3d(4, 5, 6));
  EXPECT_EQ((*pairs)[1].p_s, Eigen::Vector3d(-15, 0.25, 7));
  EXPECT_EQ((*pairs)[1].p_w, Eigen::Vector3d(100, -200.125, 300));
  EXPECT_EQ((*pairs)[2].p_w, Eigen::Vector3d(10, 11, 12));
}

TEST(PointPairsCsvTest, ErrorsNameLineAndColumn) {
  const std::string header = "x_s,y_s,z_s,x_w,y_w,z_w\n";
  const std::string ok = "1,2,3,4,5,6\n";
  const std::vector<std::pair<std::string, std::vector<std::string>>> cases = {
      {"", {"pairs.csv", "no header"}},
      {"# only a comment\n\n", {"no header"}},
      {"1,2,3,4,5,6\n", {"pairs.csv:1", "header"}},
      {"x_s,y_s,z_s,x_w,y_w\n", {"pairs.csv:1", "header"}},
      {"# c\nx_s,y_s,z,x_w,y_w,z_w\n", {"pairs.csv:2", "column 3", "'z'", "z_s"}},
      {"X_S,y_s,z_s,x_w,y_w,z_w\n", {"pairs.csv:1", "column 1"}},
      {header + ok + "1,2,3,4,5\n" + ok, {"pairs.csv:3", "6 columns", "got 5"}},
      {header + ok + "1,2,3,4,5,6,7\n" + ok, {"pairs.csv:3", "got 7"}},
      {header + ok + ok + "# x\n1,2,abc,4,5,6\n", {"pairs.csv:5", "column 3", "z_s", "'abc'"}},
      {header + ok + "1,2,3,4,,6\n" + ok, {"pairs.csv:3", "column 5", "y_w", "not a number"}},
      {header + ok + "1,2,3,4,5,1.5mm\n" + ok, {"pairs.csv:3", "column 6", "not a number"}},
      {header + ok + "nan,2,3,4,5,6\n" + ok, {"pairs.csv:3", "column 1", "not finite"}},
      {header + ok + "1,2,3,inf,5,6\n" + ok, {"pairs.csv:3", "column 4", "not finite"}},
      {header + ok + ok, {"pairs.csv", "at least 3", "got 2"}},
  };
  for (const auto& [text, parts] : cases) {
    absl::StatusOr<std::vector<PointPair>> r = ParsePointPairsCsv(text, "pairs.csv");
    ASSERT_FALSE(r.ok()) << text;
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << text;
    for (const std::string& part : parts) {
      EXPECT_TRUE(Contains(r.status().message(), part))
          << "'" << part << "' not in: " << r.status() << "\nfor text:\n"
          << text;
    }
  }
}

TEST(PointPairsCsvTest, ReadsFileAndCalibrates) {
  Rng rng(77);
  const Eigen::Isometry3d truth = RandomTransform(rng);
  const std::vector<PointPair> pairs = MakePairs(truth, 10, 0.05, rng);
  std::string text = "# generated\nx_s,y_s,z_s,x_w,y_w,z_w\n";
  for (const PointPair& p : pairs) {
    absl::StrAppend(&text, p.p_s.x(), ",", p.p_s.y(), ",", p.p_s.z(), ",", p.p_w.x(), ",",
                    p.p_w.y(), ",", p.p_w.z(), "\n");
  }
  const std::string path = ::testing::TempDir() + "/inkcell_hand_eye_pairs.csv";
  ASSERT_TRUE(WriteFileAtomic(path, text).ok());
  absl::StatusOr<std::vector<PointPair>> read = ReadPointPairsCsv(path);
  ASSERT_TRUE(read.ok()) << read.status();
  ASSERT_EQ(read->size(), pairs.size());
  absl::StatusOr<HandEyeResult> r = CalibrateHandEye(*read, HandEyeOptions());
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_LE(r->rms_mm, 0.1);
  EXPECT_LT(RotationErrorDeg(r->T_W_S, truth), 0.05);

  absl::StatusOr<std::vector<PointPair>> missing =
      ReadPointPairsCsv(::testing::TempDir() + "/inkcell_no_such_file.csv");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  ASSERT_TRUE(WriteFileAtomic(path, "x_s,y_s,z_s,x_w,y_w,z_w\n1,2,3,4,5,6\noops\n").ok());
  absl::StatusOr<std::vector<PointPair>> bad = ReadPointPairsCsv(path);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(Contains(bad.status().message(), path + ":3")) << bad.status();
}

}  // namespace
}  // namespace inkcell::planning
