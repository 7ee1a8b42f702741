#include "services/motion/core/trajectory.h"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "common/file_util.h"
#include "common/raster.h"
#include "gtest/gtest.h"
#include "services/motion/core/trajectory_plot.h"

namespace inkcell::motion {
namespace {

constexpr absl::string_view kHeader = "t,q1,q2,q3,q4,q5,q6,q7,valve\n";

// A fresh directory for this test's files.
std::string TempDir() {
  const std::string dir = absl::StrCat(::testing::TempDir(), "/trajectory_test_", ::getpid());
  std::filesystem::create_directories(dir);
  return dir;
}

// Removes TempDir() after all tests.
class TempDirCleanup : public ::testing::Environment {
 public:
  void TearDown() override { std::filesystem::remove_all(TempDir()); }
};
[[maybe_unused]] ::testing::Environment* const kCleanup =
    ::testing::AddGlobalTestEnvironment(new TempDirCleanup);

// `seconds` of smooth motion at `cycle_s`: sinusoids on the robot joints, a slow turntable ramp
// of `table_rad` over the whole run, the valve on in two spans.
Trajectory MakeTrajectory(double seconds, double cycle_s = 0.001, double table_rad = 1.0) {
  Trajectory traj;
  traj.cycle_s = cycle_s;
  const auto n = static_cast<std::size_t>(std::llround(seconds / cycle_s)) + 1;
  traj.samples.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    TrajectorySample& s = traj.samples[k];
    s.t = static_cast<double>(k) * cycle_s;
    for (int j = 0; j < 6; ++j) {
      // Peak speed (0.3 + 0.1 j) · 0.5 (j + 1) ≤ 2.4 rad/s, below the 3.14 rad/s limit.
      s.q[j] = (0.3 + 0.1 * j) * std::sin(0.5 * (j + 1) * s.t + j) - 0.5 + 0.2 * j;
    }
    s.q[6] = table_rad * s.t / seconds;
    s.valve = (s.t >= 0.2 * seconds && s.t < 0.45 * seconds) ||
              (s.t >= 0.6 * seconds && s.t < 0.85 * seconds);
  }
  return traj;
}

AxisLimits Limits() {
  AxisLimits l;
  l.pos_min.fill(-2 * M_PI);
  l.pos_max.fill(2 * M_PI);
  l.vel = {3.14, 3.14, 3.14, 3.14, 3.14, 3.14, 1.5};
  l.acc.fill(10.0);
  l.jerk.fill(100.0);
  return l;
}

absl::StatusOr<Trajectory> Parse(absl::string_view text, std::size_t max_rows = 1000) {
  TrajectoryReadOptions options;
  options.max_rows = max_rows;
  return ParseTrajectoryCsv(text, options);
}

// Expects INVALID_ARGUMENT whose message contains every `parts` substring.
void ExpectInvalid(const absl::StatusOr<Trajectory>& result,
                   std::initializer_list<absl::string_view> parts) {
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument) << result.status();
  for (absl::string_view part : parts) {
    EXPECT_NE(result.status().message().find(part), absl::string_view::npos)
        << "'" << result.status().message() << "' lacks '" << part << "'";
  }
}

constexpr absl::string_view kRow0 = "0.000000,0,0,0,0,0,0,0,0\n";
constexpr absl::string_view kRow1 = "0.001000,0.1,0.2,0.3,0.4,0.5,0.6,0.7,1\n";

TEST(TrajectoryCsvTest, RoundTripIsExactToPrintedPrecision) {
  const Trajectory traj = MakeTrajectory(2.0);
  const std::string path = TempDir() + "/round_trip.csv";
  ASSERT_TRUE(WriteTrajectoryCsv(path, traj).ok());
  const absl::StatusOr<Trajectory> back = ReadTrajectoryCsv(path, {});
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->samples.size(), traj.samples.size());
  EXPECT_NEAR(back->cycle_s, traj.cycle_s, 1e-12);
  for (std::size_t k = 0; k < traj.samples.size(); ++k) {
    const TrajectorySample& a = traj.samples[k];
    const TrajectorySample& b = back->samples[k];
    ASSERT_NEAR(b.t, a.t, 0.5e-6 + 1e-12) << k;
    for (int j = 0; j < 7; ++j) ASSERT_NEAR(b.q[j], a.q[j], 0.5e-9 + 1e-15) << k << " " << j;
    ASSERT_EQ(b.valve, a.valve) << k;
  }
  // Writing what was read gives the same bytes.
  const std::string again = TempDir() + "/round_trip_again.csv";
  ASSERT_TRUE(WriteTrajectoryCsv(again, *back).ok());
  EXPECT_EQ(*ReadFileToString(path), *ReadFileToString(again));
}

// What the file's 9 decimals do to jerk measured by finite differences: a constant jerk read
// back over one cycle is off by at most 8 × 0.5e-9 rad / dt³ (4 rad/s³ at 1 ms, the bound the
// planner's tests allow for), while a step of acceleration between two samples shows at least
// half over that window (a third difference with a step of w reads a step Δa as Δa / w or less).
TEST(TrajectoryCsvTest, ThirdDifferencesOverOneCycleKeepJerkToTheFilesPrecision) {
  Trajectory traj;
  traj.cycle_s = 0.001;
  const double dt = traj.cycle_s;
  // Per axis q = offset + jerk·t³/6 over 2 s, offsets up to ±6 rad (the most digits), and on
  // q7 an acceleration step of 1 rad/s² at t = 1 s.
  const std::array<double, kAxes> jerk = {100, -250, 500, 37, -499, 1, 0};
  for (int k = 0; k <= 2000; ++k) {
    TrajectorySample s;
    s.t = k * dt;
    for (int j = 0; j < kAxes; ++j) {
      s.q[j] = (j % 2 == 0 ? 6.1 : -5.9) + jerk[j] * s.t * s.t * s.t / 6;
    }
    s.q[6] += s.t > 1.0 ? 0.5 * (s.t - 1.0) * (s.t - 1.0) : 0.0;
    traj.samples.push_back(s);
  }
  const std::string path = TempDir() + "/jerk.csv";
  ASSERT_TRUE(WriteTrajectoryCsv(path, traj).ok());
  const absl::StatusOr<Trajectory> back = ReadTrajectoryCsv(path, {});
  ASSERT_TRUE(back.ok()) << back.status();
  const double noise = 8 * 0.5e-9 / (dt * dt * dt);
  double worst = 0, step = 0;
  for (std::size_t k = 1; k + 2 < back->samples.size(); ++k) {
    const auto& q = back->samples;
    for (int j = 0; j < kAxes; ++j) {
      const double fd =
          (q[k + 2].q[j] - 3 * q[k + 1].q[j] + 3 * q[k].q[j] - q[k - 1].q[j]) / (dt * dt * dt);
      if (j < 6) worst = std::max(worst, std::abs(fd - jerk[j]));
      if (j == 6) step = std::max(step, std::abs(fd));
    }
  }
  EXPECT_LE(worst, noise);
  EXPECT_GT(worst, 0.1);  // the rounding is there: the bound is not vacuous
  // The step: 1 rad/s² reads as ≥ 500 rad/s³ over one cycle, the default jerk limit.
  EXPECT_GE(step, 0.5 / dt - noise);
  EXPECT_LE(step, 1 / dt + noise);
}

TEST(TrajectoryCsvTest, WritesTheDocumentedFormat) {
  Trajectory traj;
  traj.samples.resize(2);
  traj.samples[1].t = 0.001;
  traj.samples[1].q = {1.5, -2.25, 1e-10, -1e-10, 3.141592653589793, 0, -100};
  traj.samples[1].valve = true;
  const std::string path = TempDir() + "/format.csv";
  ASSERT_TRUE(WriteTrajectoryCsv(path, traj).ok());
  EXPECT_EQ(*ReadFileToString(path),
            absl::StrCat(kHeader,
                         "0.000000,0.000000000,0.000000000,0.000000000,0.000000000,0.000000000,"
                         "0.000000000,0.000000000,0\n"
                         "0.001000,1.500000000,-2.250000000,0.000000000,0.000000000,3.141592654,"
                         "0.000000000,-100.000000000,1\n"));
}

// The writer's own fixed-point formatting agrees with std::to_chars(fixed) digit for digit.
TEST(TrajectoryCsvTest, NumbersAreFormattedLikeToChars) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> wide(-30.0, 30.0);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::vector<double> values = {1.0 / 1024, -1.0 / 1024,  0.5e-9,        1.5e-9,       2.5e-9,
                                -2.5e-9,    0.9999999995, 0.99999999949, 1234.5678901, 999999.0,
                                3e-10,      -3e-10,       M_PI,          -M_PI,        1e-9};
  for (int i = 0; i < 20000; ++i) values.push_back(i % 2 ? wide(rng) : unit(rng) * 1e-6);
  Trajectory traj;
  traj.samples.resize((values.size() + 6) / 7);
  for (std::size_t k = 0; k < traj.samples.size(); ++k) {
    traj.samples[k].t = static_cast<double>(k) * traj.cycle_s;
    for (int j = 0; j < 7; ++j) {
      const std::size_t i = 7 * k + j;
      traj.samples[k].q[j] = i < values.size() ? values[i] : 0.0;
    }
  }
  const std::string path = TempDir() + "/format_random.csv";
  ASSERT_TRUE(WriteTrajectoryCsv(path, traj).ok());
  const std::string text = *ReadFileToString(path);
  std::size_t pos = text.find('\n') + 1;
  for (std::size_t k = 0; k < traj.samples.size(); ++k) {
    const std::size_t end = text.find('\n', pos);
    const std::string line = text.substr(pos, end - pos);
    pos = end + 1;
    char buf[64];
    std::string expected = std::string(
        buf, std::to_chars(buf, buf + sizeof(buf), static_cast<double>(k) * traj.cycle_s,
                           std::chars_format::fixed, 6)
                 .ptr);
    for (int j = 0; j < 7; ++j) {
      std::string field(buf, std::to_chars(buf, buf + sizeof(buf), traj.samples[k].q[j],
                                           std::chars_format::fixed, 9)
                                 .ptr);
      if (field == "-0.000000000") field = "0.000000000";  // the writer never prints "-0"
      absl::StrAppend(&expected, ",", field);
    }
    absl::StrAppend(&expected, ",0");
    ASSERT_EQ(line, expected) << "row " << k;
  }
}

TEST(TrajectoryCsvTest, WriterRejectsBadTrajectories) {
  const std::string path = TempDir() + "/bad.csv";
  EXPECT_EQ(WriteTrajectoryCsv(path, Trajectory{}).code(), absl::StatusCode::kInvalidArgument);
  Trajectory traj = MakeTrajectory(0.01);
  traj.samples[3].q[2] = std::nan("");
  const absl::Status nan = WriteTrajectoryCsv(path, traj);
  EXPECT_EQ(nan.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(nan.message().find("samples[3].q[2]"), absl::string_view::npos) << nan;
  traj = MakeTrajectory(0.01);
  traj.samples[4].t += 1e-4;
  const absl::Status time = WriteTrajectoryCsv(path, traj);
  EXPECT_EQ(time.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(time.message().find("samples[4].t"), absl::string_view::npos) << time;
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_EQ(WriteTrajectoryCsv(TempDir() + "/no/such/dir/t.csv", MakeTrajectory(0.01)).code(),
            absl::StatusCode::kNotFound);
}

TEST(TrajectoryCsvTest, ParsesLenientButEquivalentForms) {
  // CRLF, a byte-order mark, spaces around fields, a final line without '\n', trailing blanks.
  const absl::StatusOr<Trajectory> crlf = Parse(
      "\xEF\xBB\xBFt,q1,q2,q3,q4,q5,q6,q7,valve\r\n0,0,0,0,0,0,0,0,0\r\n 0.001 ,1,2,3,4,5,6,7, "
      "1\r\n"
      "0.002,1,2,3,4,5,6,7,0\n\n\n");
  ASSERT_TRUE(crlf.ok()) << crlf.status();
  ASSERT_EQ(crlf->samples.size(), 3u);
  EXPECT_DOUBLE_EQ(crlf->samples[1].q[6], 7.0);
  EXPECT_TRUE(crlf->samples[1].valve);
  EXPECT_NEAR(crlf->cycle_s, 0.001, 1e-15);
  const absl::StatusOr<Trajectory> no_newline =
      Parse(absl::StrCat(kHeader, kRow0, "0.001,0,0,0,0,0,0,0,1"));
  ASSERT_TRUE(no_newline.ok()) << no_newline.status();
  EXPECT_EQ(no_newline->samples.size(), 2u);
  // A single row is a valid (standing) trajectory.
  const absl::StatusOr<Trajectory> one = Parse(absl::StrCat(kHeader, kRow0));
  ASSERT_TRUE(one.ok()) << one.status();
  EXPECT_EQ(one->samples.size(), 1u);
  // A cycle that is not a whole number of µs: printed steps alternate between 333 and 334 µs.
  Trajectory third = MakeTrajectory(0.1, 1.0 / 3000.0);
  const std::string path = TempDir() + "/third.csv";
  ASSERT_TRUE(WriteTrajectoryCsv(path, third).ok());
  const absl::StatusOr<Trajectory> back = ReadTrajectoryCsv(path, {});
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_NEAR(back->cycle_s, 1.0 / 3000.0, 1e-8);
}

TEST(TrajectoryCsvTest, ParseErrorsNameTheLineAndColumn) {
  ExpectInvalid(Parse(absl::StrCat("t,q1,q2,q3,q4,q5,q6,valve\n", kRow0)),
                {"traj.csv:1:", "header must be exactly"});
  ExpectInvalid(Parse(absl::StrCat("T,q1,q2,q3,q4,q5,q6,q7,valve\n", kRow0)), {":1:", "header"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, "0.001,1,2,3,4,5,6,7\n")),
                {"traj.csv:3:", "expected 9 columns", "got 8"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, "0.001,1,2,3,4,5,6,7,0,0\n")),
                {":3:", "got 10"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, kRow1, "0.002,1,nan,3,4,5,6,7,0\n")),
                {"traj.csv:4:", "column 3 (q2)", "not a finite number", "'nan'"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, "0.001,1,2,3,4,5,6,inf,0\n")),
                {":3:", "column 8 (q7)", "'inf'"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, "0.001,1,2,3,4,5,6,1e999,0\n")),
                {":3:", "column 8 (q7)"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, "0.001,1,2,3x,4,5,6,7,0\n")),
                {":3:", "column 4 (q3)", "'3x'"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, "0.001,1,2,,4,5,6,7,0\n")),
                {":3:", "column 4 (q3)"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, kRow1, "0.002,1,2,3,4,5,6,7,2\n")),
                {"traj.csv:4:", "column 9 (valve)", "must be 0 or 1", "'2'"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, "0.001,1,2,3,4,5,6,7,1.0\n")),
                {":3:", "column 9 (valve)", "'1.0'"});
  // Non-uniform time: the third step is 2 ms instead of 1 ms.
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, kRow1, "0.002000,0,0,0,0,0,0,0,0\n",
                                   "0.004000,0,0,0,0,0,0,0,0\n")),
                {"traj.csv:5:", "column 1 (t)", "differs from the cycle", "line 3"});
  // 1 µs of jitter is tolerated, 2 µs is not.
  EXPECT_TRUE(Parse(absl::StrCat(kHeader, kRow0, kRow1, "0.002001,0,0,0,0,0,0,0,0\n")).ok());
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, kRow1, "0.002002,0,0,0,0,0,0,0,0\n")),
                {":4:", "column 1 (t)"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, "0.000000,0,0,0,0,0,0,0,0\n")),
                {":3:", "column 1 (t)", "must increase"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, "-0.001,0,0,0,0,0,0,0,0\n")),
                {":3:", "must increase"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, "0.500000,0,0,0,0,0,0,0,0\n", kRow1)),
                {"traj.csv:2:", "column 1 (t)", "first time must be 0", "0.500000"});
  ExpectInvalid(Parse(""), {"traj.csv:1:", "empty file"});
  ExpectInvalid(Parse(kHeader), {"traj.csv:1:", "no data rows"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, "\n")), {":1:", "no data rows"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, "\n", kRow1)), {"traj.csv:3:", "empty line"});
  ExpectInvalid(Parse(absl::StrCat(kHeader, kRow0, std::string(300, '1'), "\n")),
                {":3:", "bytes long"});
  // Name hint in the message.
  ExpectInvalid(ParseTrajectoryCsv("", {}, "run7.csv"), {"run7.csv:1:"});
}

TEST(TrajectoryCsvTest, RowLimit) {
  std::string text(kHeader);
  for (int k = 0; k < 6; ++k) {
    absl::StrAppend(&text, "0.00", k, ",0,0,0,0,0,0,0,0\n");
  }
  EXPECT_TRUE(Parse(text, 6).ok());
  ExpectInvalid(Parse(text, 5), {"traj.csv:7:", "more than max_rows = 5"});
  // The file reader refuses a file too large for the row limit before reading it.
  const std::string path = TempDir() + "/rows.csv";
  ASSERT_TRUE(WriteFileAtomic(path, text).ok());
  TrajectoryReadOptions options;
  options.max_rows = 6;
  EXPECT_TRUE(ReadTrajectoryCsv(path, options).ok());
  options.max_rows = 5;
  EXPECT_EQ(ReadTrajectoryCsv(path, options).status().code(), absl::StatusCode::kInvalidArgument);
  ASSERT_TRUE(WriteFileAtomic(path, absl::StrCat(text, std::string(10000, '\n'))).ok());
  options.max_rows = 6;
  const absl::Status big = ReadTrajectoryCsv(path, options).status();
  EXPECT_EQ(big.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(big.message().find("above the limit"), absl::string_view::npos) << big;
}

TEST(TrajectoryCsvTest, MissingFileIsNotFound) {
  const absl::StatusOr<Trajectory> r = ReadTrajectoryCsv(TempDir() + "/does_not_exist.csv", {});
  EXPECT_EQ(r.status().code(), absl::StatusCode::kNotFound);
}

TEST(TrajectoryCsvTest, ThirtySecondsWriteAndReadQuickly) {
  const Trajectory traj = MakeTrajectory(30.0);
  ASSERT_EQ(traj.samples.size(), 30001u);
  const std::string path = TempDir() + "/thirty.csv";
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(WriteTrajectoryCsv(path, traj).ok());
  const auto t1 = std::chrono::steady_clock::now();
  const absl::StatusOr<Trajectory> back = ReadTrajectoryCsv(path, {});
  const auto t2 = std::chrono::steady_clock::now();
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->samples.size(), traj.samples.size());
  // The reader reserves the rows the file has (a byte-count estimate held ~6x as many).
  EXPECT_LE(back->samples.capacity(), traj.samples.size() + 1);
  const double write_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
  const double read_ms = std::chrono::duration<double, std::milli>(t2 - t1).count();
  std::printf("30001 rows (%ju bytes): write %.1f ms, read %.1f ms\n",
              static_cast<std::uintmax_t>(std::filesystem::file_size(path)), write_ms, read_ms);
  // Generous bounds (shared, possibly unoptimised builds): this is about not being quadratic.
  EXPECT_LT(write_ms, 1000);
  EXPECT_LT(read_ms, 1000);
}

// Pixels that are clearly the violation red (220, 0, 0) or close to it.
int CountRed(const Image& image) {
  int count = 0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const Rgb c = GetPixel(image, x, y);
      if (c.r > 200 && c.g < 40 && c.b < 40) ++count;
    }
  }
  return count;
}

TEST(TrajectoryPlotTest, WritesAPngOfTheDocumentedSizeWithoutRedWhenWithinLimits) {
  const std::string path = TempDir() + "/ok.png";
  ASSERT_TRUE(WriteTrajectoryPlot(path, MakeTrajectory(30.0), Limits()).ok());
  const absl::StatusOr<Image> image = ReadPng(path);
  ASSERT_TRUE(image.ok()) << image.status();
  EXPECT_EQ(image->width, kTrajectoryPlotWidth);
  EXPECT_EQ(image->height, kTrajectoryPlotHeight);
  EXPECT_EQ(CountRed(*image), 0);
}

TEST(TrajectoryPlotTest, MarksAnOverLimitSampleInRed) {
  Trajectory traj = MakeTrajectory(30.0);
  // One sample of q2 jumps by 10 mrad: 10 rad/s over two cycles against a 3.14 rad/s limit.
  traj.samples[12000].q[1] += 0.01;
  const std::string path = TempDir() + "/over.png";
  ASSERT_TRUE(WriteTrajectoryPlot(path, traj, Limits()).ok());
  const absl::StatusOr<Image> image = ReadPng(path);
  ASSERT_TRUE(image.ok()) << image.status();
  EXPECT_EQ(image->width, kTrajectoryPlotWidth);
  EXPECT_EQ(image->height, kTrajectoryPlotHeight);
  EXPECT_GT(CountRed(*image), 20);
}

// The plot's colours the checks below look for (trajectory_plot.cc).
constexpr Rgb kWhite{255, 255, 255};
constexpr Rgb kFrameGrey{90, 90, 90};
constexpr Rgb kQ1Blue{31, 119, 180};
constexpr Rgb kQ2Orange{255, 127, 14};
constexpr Rgb kQ7Black{40, 40, 40};

// A data rectangle found in the picture from its frame: columns [x0, x1], rows [y0, y1].
struct PlotBox {
  int x0 = 0, x1 = 0, y0 = 0, y1 = 0;
};

// Runs of indices whose count is at least `min_count`, each run as [first, last].
std::vector<std::pair<int, int>> Runs(const std::vector<int>& count, int min_count) {
  std::vector<std::pair<int, int>> runs;
  for (int i = 0; i < static_cast<int>(count.size()); ++i) {
    if (count[i] < min_count) continue;
    if (!runs.empty() && runs.back().second == i - 1) {
      runs.back().second = i;
    } else {
      runs.emplace_back(i, i);
    }
  }
  return runs;
}

// The panels, top to bottom, found as the long frame-grey lines (the frame is drawn last).
std::vector<PlotBox> FindPanels(const Image& image) {
  std::vector<int> per_row(image.height, 0), per_col(image.width, 0);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      if (GetPixel(image, x, y) == kFrameGrey) {
        ++per_row[y];
        ++per_col[x];
      }
    }
  }
  const std::vector<std::pair<int, int>> rows = Runs(per_row, image.width / 2);
  const std::vector<std::pair<int, int>> cols = Runs(per_col, 100);
  std::vector<PlotBox> boxes;
  if (cols.size() != 2 || rows.size() % 2 != 0) return boxes;
  for (std::size_t i = 0; i + 1 < rows.size(); i += 2) {
    boxes.push_back(
        {cols[0].second + 1, cols[1].first - 1, rows[i].second + 1, rows[i + 1].first - 1});
  }
  return boxes;
}

// Mean row of the pixels of `color` in each column of `box`; NaN where the column has none.
std::vector<double> CurveRows(const Image& image, const PlotBox& box, Rgb color) {
  std::vector<double> rows;
  for (int x = box.x0; x <= box.x1; ++x) {
    double sum = 0;
    int n = 0;
    for (int y = box.y0; y <= box.y1; ++y) {
      if (GetPixel(image, x, y) == color) {
        sum += y;
        ++n;
      }
    }
    rows.push_back(n > 0 ? sum / n : std::nan(""));
  }
  return rows;
}

// Fits row = a + b·value over the columns where the curve was found; returns {a, b, RMS px}.
struct RowFit {
  double a = 0, b = 0, rms = 1e9;
  int columns = 0;
};
RowFit FitRows(const std::vector<double>& rows, const std::vector<double>& values) {
  double n = 0, sv = 0, sr = 0, svv = 0, svr = 0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (std::isnan(rows[i])) continue;
    n += 1;
    sv += values[i];
    sr += rows[i];
    svv += values[i] * values[i];
    svr += values[i] * rows[i];
  }
  RowFit f;
  f.columns = static_cast<int>(n);
  if (n < 2) return f;
  f.b = (n * svr - sv * sr) / (n * svv - sv * sv);
  f.a = (sr - f.b * sv) / n;
  double e = 0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (!std::isnan(rows[i])) e += std::pow(rows[i] - (f.a + f.b * values[i]), 2);
  }
  f.rms = std::sqrt(e / n);
  return f;
}

// Residual RMS (px) of `rows` against row = a + b·value with a given fit.
double RmsAgainst(const RowFit& f, const std::vector<double>& rows,
                  const std::vector<double>& values) {
  double e = 0;
  int n = 0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    if (std::isnan(rows[i])) continue;
    e += std::pow(rows[i] - (f.a + f.b * values[i]), 2);
    ++n;
  }
  return n > 0 ? std::sqrt(e / n) : 1e9;
}

int NonBackground(const Image& image) {
  int n = 0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) n += !(GetPixel(image, x, y) == kWhite);
  }
  return n;
}

// Axis j of MakeTrajectory(seconds, ., table_rad) at time t (its definition, written out).
double MadeQ(int j, double t, double seconds, double table_rad) {
  if (j == 6) return table_rad * t / seconds;
  return (0.3 + 0.1 * j) * std::sin(0.5 * (j + 1) * t + j) - 0.5 + 0.2 * j;
}

TEST(TrajectoryPlotTest, CurvesLieWhereTheSamplesSay) {
  const std::string path = TempDir() + "/curves.png";
  ASSERT_TRUE(WriteTrajectoryPlot(path, MakeTrajectory(30.0), Limits()).ok());
  const absl::StatusOr<Image> image = ReadPng(path);
  ASSERT_TRUE(image.ok()) << image.status();
  // Positions and velocities: two panels, the full width less the tick labels.
  const std::vector<PlotBox> panels = FindPanels(*image);
  ASSERT_EQ(panels.size(), 2u);
  const PlotBox& pos = panels[0];
  EXPECT_GT(pos.x1 - pos.x0, kTrajectoryPlotWidth * 3 / 4);
  EXPECT_GT(pos.y1 - pos.y0, kTrajectoryPlotHeight / 4);
  EXPECT_LT(pos.y1, panels[1].y0);
  // Column x shows time (x - x0) / (x1 - x0) · 30 s. q1's pixels follow its sine up to a linear
  // value scale, higher values higher up; q2 shares that scale (same panel).
  std::vector<double> q1, q2;
  for (int x = pos.x0; x <= pos.x1; ++x) {
    const double t = 30.0 * (x - pos.x0) / (pos.x1 - pos.x0);
    q1.push_back(MadeQ(0, t, 30.0, 1.0));
    q2.push_back(MadeQ(1, t, 30.0, 1.0));
  }
  const std::vector<double> rows1 = CurveRows(*image, pos, kQ1Blue);
  const RowFit fit = FitRows(rows1, q1);
  // Where other curves cross it they hide it (q1 is drawn first).
  EXPECT_GT(fit.columns, (pos.x1 - pos.x0) * 3 / 4) << "q1 is drawn across the whole panel";
  EXPECT_LT(fit.rms, 1.5) << "q1's pixels are off its values";
  EXPECT_LT(fit.b, 0) << "larger values must be drawn higher";
  // The panel's value range holds every position (q2 reaches about 1.0 rad, q1 about -0.8).
  EXPECT_LT(std::abs(fit.b) * (1.0 - -0.8), pos.y1 - pos.y0);
  EXPECT_GT(std::abs(fit.b) * (1.0 - -0.8), (pos.y1 - pos.y0) / 2.0);
  EXPECT_LT(RmsAgainst(fit, CurveRows(*image, pos, kQ2Orange), q2), 1.5);
  // A shifted copy of the truth does not fit: the check can tell a misplaced curve.
  std::vector<double> q1_late;
  for (int x = pos.x0; x <= pos.x1; ++x) {
    q1_late.push_back(MadeQ(0, 30.0 * (x - pos.x0) / (pos.x1 - pos.x0) + 1.0, 30.0, 1.0));
  }
  EXPECT_GT(FitRows(rows1, q1_late).rms, 3.0);
  // Ink, not paint: curves, text, grid and valve shading cover some but not most of the picture.
  const int ink = NonBackground(*image);
  EXPECT_GT(ink, kTrajectoryPlotWidth * kTrajectoryPlotHeight / 10);
  EXPECT_LT(ink, kTrajectoryPlotWidth * kTrajectoryPlotHeight * 55 / 100);  // about 41 %
}

TEST(TrajectoryPlotTest, HandlesShortAndTurntableHeavyTrajectories) {
  const std::string dir = TempDir();
  // Fewer samples than pixel columns, and a turntable turning 4π rad: q7 gets its own panel
  // between positions and velocities, where it is a straight ramp from 0 to 4π.
  // Limits it stays within, so that no violation shading covers the ramp.
  AxisLimits limits = Limits();
  limits.vel[6] = 30.0;
  limits.pos_max[6] = 20.0;
  ASSERT_TRUE(
      WriteTrajectoryPlot(dir + "/short.png", MakeTrajectory(0.5, 0.001, 4 * M_PI), limits).ok());
  const absl::StatusOr<Image> image = ReadPng(dir + "/short.png");
  ASSERT_TRUE(image.ok()) << image.status();
  EXPECT_EQ(image->width, kTrajectoryPlotWidth);
  EXPECT_EQ(image->height, kTrajectoryPlotHeight);
  const std::vector<PlotBox> panels = FindPanels(*image);
  ASSERT_EQ(panels.size(), 3u);
  const PlotBox& table = panels[1];
  EXPECT_LT(table.y1 - table.y0, panels[0].y1 - panels[0].y0) << "the turntable panel is small";
  std::vector<double> q7;
  for (int x = table.x0; x <= table.x1; ++x) {
    q7.push_back(MadeQ(6, 0.5 * (x - table.x0) / (table.x1 - table.x0), 0.5, 4 * M_PI));
  }
  const RowFit fit = FitRows(CurveRows(*image, table, kQ7Black), q7);
  EXPECT_GT(fit.columns, (table.x1 - table.x0) * 8 / 10);
  EXPECT_LT(fit.rms, 1.5);
  EXPECT_LT(fit.b, 0);
  // The ramp spans the panel's height less a 6 % margin at each end.
  EXPECT_NEAR(std::abs(fit.b) * 4 * M_PI, (table.y1 - table.y0) / 1.12, 3.0);
  EXPECT_EQ(CountRed(*image), 0);

  // One sample: a dot per axis, still two panels and little ink.
  Trajectory one;
  one.samples.resize(1);
  ASSERT_TRUE(WriteTrajectoryPlot(dir + "/one.png", one, Limits()).ok());
  const absl::StatusOr<Image> dot = ReadPng(dir + "/one.png");
  ASSERT_TRUE(dot.ok()) << dot.status();
  EXPECT_EQ(FindPanels(*dot).size(), 2u);
  EXPECT_LT(NonBackground(*dot), NonBackground(*image));
}

TEST(TrajectoryPlotTest, RejectsBadInput) {
  const std::string path = TempDir() + "/bad.png";
  EXPECT_EQ(WriteTrajectoryPlot(path, Trajectory{}, Limits()).code(),
            absl::StatusCode::kInvalidArgument);
  AxisLimits limits = Limits();
  limits.vel[3] = 0;
  const absl::Status vel = WriteTrajectoryPlot(path, MakeTrajectory(0.1), limits);
  EXPECT_EQ(vel.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(vel.message().find("limits.vel[3]"), absl::string_view::npos) << vel;
  Trajectory traj = MakeTrajectory(0.1);
  traj.samples[5].t = traj.samples[4].t;
  EXPECT_EQ(WriteTrajectoryPlot(path, traj, Limits()).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(std::filesystem::exists(path));
}

}  // namespace
}  // namespace inkcell::motion
