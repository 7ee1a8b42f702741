// End-to-end: `inkcell render` then `inkcell inspect` on its files.
#include <sys/wait.h>

#include <cstdlib>
#include <string>

#include "common/file_util.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace inkcell {
namespace {

int Sh(const std::string& args, const std::string& dir) {
  const std::string cmd = std::string(INKCELL_CLI) + " " + args + " > '" + dir + "/out' 2> '" +
                          dir + "/err' < /dev/null";
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

// `inkcell inspect` on a pair it must not judge: exit 3, "refused (CODE)" on stderr, no report.
void ExpectInspectRefused(const std::string& before, const std::string& after,
                          const std::string& extra, const std::string& code,
                          const std::string& dir) {
  const std::string report = dir + "/refused.json";
  EXPECT_EQ(
      Sh("inspect --before " + before + " --after " + after + " --out " + report + extra, dir), 3)
      << code;
  EXPECT_NE(ReadFileToString(dir + "/err").value_or("").find("refused (" + code + ")"),
            std::string::npos)
      << ReadFileToString(dir + "/err").value_or("");
  EXPECT_FALSE(ReadFileToString(report).ok()) << "a refused pair wrote a report";
}

TEST(CliInspectTest, RenderThenInspectMatchesTheTruth) {
  const std::string d = ::testing::TempDir() + "/inkcell_cli_inspect";
  std::system(("rm -rf '" + d + "' && mkdir -p '" + d + "'").c_str());
  ASSERT_EQ(Sh("render --out " + d +
                   "/r --width 480 --height 360 --offset-mm 3 --shift-x 20 "
                   "--rotate-deg 2 --brightness 1.2",
               d),
            0);
  ASSERT_EQ(Sh("inspect --before " + d + "/r.before.png --after " + d + "/r.after.png --out " + d +
                   "/rep.json --overlay " + d + "/o.png --polar-mask " + d + "/r.polar.png",
               d),
            0)
      << ReadFileToString(d + "/err").value_or("");
  const auto rep = nlohmann::json::parse(ReadFileToString(d + "/rep.json").value());
  const auto truth = nlohmann::json::parse(ReadFileToString(d + "/r.truth.json").value());
  for (const char* k : {"coverage", "overflow_of_ink", "overflow_of_groove"}) {
    // 480 × 360 (grooves 11 px): within 1.5 points here; the 1-point bound of the issue is
    // asserted at 1296 × 972 in inspection_test.
    EXPECT_NEAR(rep[k].get<double>(), truth[k].get<double>(), 0.015) << k;
  }
  EXPECT_FALSE(rep["pass"].get<bool>());  // 20 % overflow
  EXPECT_TRUE(rep["registration"].contains("correlation"));
  EXPECT_TRUE(rep.contains("regions"));
  // Bad input: one clear line, exit 1, nothing written.
  EXPECT_EQ(Sh("inspect --before " + d + "/missing.png --after " + d + "/r.after.png --out " + d +
                   "/bad.json",
               d),
            1);
  EXPECT_NE(ReadFileToString(d + "/err").value_or("").find("missing.png"), std::string::npos);
  // A pair it cannot judge is refused (exit 3) with its code, not scored: the groove mask as the
  // after image shows no ball.
  ExpectInspectRefused(d + "/r.before.png", d + "/r.groove.png", "", "ball_not_found", d);
  EXPECT_EQ(Sh("inspect --before " + d + "/r.groove.png --after " + d + "/r.groove.png --out " + d +
                   "/bad.json --segmenter nonsense",
               d),
            1);
  EXPECT_FALSE(ReadFileToString(d + "/bad.json").ok());
  EXPECT_EQ(Sh("inspect --before x.png", d), 2);
  std::system(("rm -rf '" + d + "'").c_str());
}

// The case: an orange ball on a light backdrop, 5.6 mm ink in a 6 mm groove. The ball
// is found (the outline's radius within a pixel of the truth); the report says which segmenter
// judged and states the coverage definition. The classical segmentation refuses the pair
// (exit 3, ink_edge_unresolved): the 0.2 mm bare strips along the groove edges are narrower than
// a pixel here, and judged they read ≈ 99 % for 94 %. (The accuracy per look is
// inspection_looks_test's.)
// The scan's grooves through the camera: render writes its ball's grooves and camera, inspect
// fits the pose to the image and judges on the projected band; another ball's grooves are
// refused; --grooves without --camera is an error.
TEST(CliInspectTest, TheScansGroovesAndTheCameraFromFiles) {
  const std::string d = ::testing::TempDir() + "/inkcell_cli_inspect_grooves";
  std::system(("rm -rf '" + d + "' && mkdir -p '" + d + "'").c_str());
  ASSERT_EQ(Sh("render --out " + d + "/r --width 480 --height 360 --look soft-edge", d), 0)
      << ReadFileToString(d + "/err").value_or("");
  const std::string pair = " --before " + d + "/r.before.png --after " + d + "/r.after.png";
  ASSERT_EQ(Sh("inspect" + pair + " --out " + d + "/rep.json --grooves " + d +
                   "/r.grooves.json --camera " + d + "/r.camera.json",
               d),
            0)
      << ReadFileToString(d + "/err").value_or("");
  const nlohmann::json j = nlohmann::json::parse(ReadFileToString(d + "/rep.json").value_or("{}"));
  EXPECT_EQ(j.value("groove_edge", ""), "scan_model");
  ASSERT_TRUE(j.contains("groove_model"));
  EXPECT_GT(j["groove_model"].value("samples", 0), 200);
  EXPECT_LT(j["groove_model"].value("rotation_deg", 9.0), 0.2);  // the camera file is exact
  EXPECT_NE(ReadFileToString(d + "/out").value_or("").find("grooves: the scan's"),
            std::string::npos);
  // The 12-panel ball's grooves.
  ASSERT_EQ(Sh("render --out " + d + "/o --width 480 --height 360 --pattern 12panel", d), 0);
  ExpectInspectRefused(d + "/r.before.png", d + "/r.after.png",
                       " --grooves " + d + "/o.grooves.json --camera " + d + "/r.camera.json",
                       "groove_model", d);
  EXPECT_EQ(Sh("inspect" + pair + " --out " + d + "/x.json --grooves " + d + "/r.grooves.json", d),
            1);
  EXPECT_NE(ReadFileToString(d + "/err").value_or("").find("--grooves and --camera go together"),
            std::string::npos);
  EXPECT_FALSE(ReadFileToString(d + "/x.json").ok());
}

TEST(CliInspectTest, LightBackdropAndNarrowInk) {
  const std::string d = ::testing::TempDir() + "/inkcell_cli_light";
  std::system(("rm -rf '" + d + "' && mkdir -p '" + d + "'").c_str());
  ASSERT_EQ(Sh("render --out " + d +
                   "/r --width 480 --height 360 --look light --pen-mm 5.6 --no-wick --shift-x 5 "
                   "--rotate-deg 1 --exposure 1.1",
               d),
            0)
      << ReadFileToString(d + "/err").value_or("");
  const auto truth = nlohmann::json::parse(ReadFileToString(d + "/r.truth.json").value());
  ExpectInspectRefused(d + "/r.before.png", d + "/r.after.png", " --segmenter classical",
                       "ink_edge_unresolved", d);
  for (const char* seg : {"network"}) {
    ASSERT_EQ(Sh("inspect --before " + d + "/r.before.png --after " + d + "/r.after.png --out " +
                     d + "/rep.json --segmenter " + seg,
                 d),
              0)
        << seg << ": " << ReadFileToString(d + "/err").value_or("");
    const auto rep = nlohmann::json::parse(ReadFileToString(d + "/rep.json").value());
    EXPECT_EQ(rep["segmentation"].get<std::string>(),
              std::string(seg) == "network" ? "onnx" : "classical");
    EXPECT_NE(rep["coverage_definition"].get<std::string>().find("physical"), std::string::npos);
    EXPECT_NEAR(rep["ball"]["radius_px"].get<double>(), truth["ball_px"]["radius"].get<double>(),
                1.0);
  }
  std::system(("rm -rf '" + d + "'").c_str());
}

// A recorded execution judged end to end: simulate a ball on the cell's holder, scan and plan it,
// make the joint trajectory (t,q1..q7,valve: a perfect execution), render the ink where forward
// kinematics puts the pen, inspect.
TEST(CliInspectTest, FeedbackOfAPerfectExecutionScoresFullCoverage) {
  const std::string d = ::testing::TempDir() + "/inkcell_cli_feedback";
  std::system(("rm -rf '" + d + "' && mkdir -p '" + d + "'").c_str());
  ASSERT_EQ(Sh("simulate-scan --out " + d + "/ball --seed 4 --points 200000 --on-holder", d), 0);
  ASSERT_EQ(Sh("plan " + d + "/ball.ply --out " + d + "/plan.json", d), 0);
  ASSERT_EQ(Sh("trajectory --plan " + d + "/plan.json --out " + d + "/traj.csv", d), 0);
  ASSERT_EQ(Sh("render --out " + d + "/r --truth " + d + "/ball.truth.json --feedback " + d +
                   "/traj.csv --width 648 --height 486",
               d),
            0)
      << ReadFileToString(d + "/err").value_or("");
  ASSERT_EQ(Sh("inspect --before " + d + "/r.before.png --after " + d + "/r.after.png --out " + d +
                   "/rep.json",
               d),
            0)
      << ReadFileToString(d + "/err").value_or("");
  const auto rep = nlohmann::json::parse(ReadFileToString(d + "/rep.json").value());
  const auto truth = nlohmann::json::parse(ReadFileToString(d + "/r.truth.json").value());
  EXPECT_GE(truth["coverage"].get<double>(), 0.99);
  EXPECT_GE(rep["coverage"].get<double>(), 0.99);
  EXPECT_LE(rep["overflow_of_ink"].get<double>(), 0.01);
  EXPECT_TRUE(rep["pass"].get<bool>());
  std::system(("rm -rf '" + d + "'").c_str());
}

}  // namespace
}  // namespace inkcell
