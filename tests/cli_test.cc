// End-to-end: the `inkcell` binary on simulated scans, through its file contracts.
#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "Eigen/Geometry"
#include "absl/strings/match.h"
#include "common/file_util.h"
#include "common/json_util.h"
#include "common/random.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"
#include "sim/scan/scan_simulator.h"

namespace inkcell {
namespace {

struct Result {
  int code = -1;
  std::string out, err;
};

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = ::testing::TempDir() + "/inkcell_cli_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name();
    std::system(("rm -rf '" + dir_ + "' && mkdir -p '" + dir_ + "'").c_str());
  }
  void TearDown() override { std::system(("rm -rf '" + dir_ + "'").c_str()); }

  Result Run(const std::string& args) {
    const std::string out = dir_ + "/stdout", err = dir_ + "/stderr";
    const std::string cmd =
        std::string(INKCELL_CLI) + " " + args + " > '" + out + "' 2> '" + err + "' < /dev/null";
    const int status = std::system(cmd.c_str());
    Result r;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = ReadFileToString(out).value_or("");
    r.err = ReadFileToString(err).value_or("");
    return r;
  }
  std::string P(const std::string& name) const { return dir_ + "/" + name; }
  bool Exists(const std::string& name) const {
    struct stat st {};
    return ::stat(P(name).c_str(), &st) == 0;
  }
  nlohmann::json Json(const std::string& name) const {
    return nlohmann::json::parse(ReadFileToString(P(name)).value_or("null"));
  }
  std::string dir_;
};

TEST_F(CliTest, HelpForEveryCommand) {
  for (const char* c :
       {"simulate-scan", "scan", "plan", "trajectory", "demo", "render", "inspect", "execute"}) {
    Result r = Run(std::string(c) + " --help");
    EXPECT_EQ(r.code, 0) << c;
    EXPECT_NE(r.out.find("usage: inkcell"), std::string::npos) << c;
  }
  EXPECT_EQ(Run("").code, 2);
  EXPECT_EQ(Run("frobnicate").code, 2);
  EXPECT_EQ(Run("scan --out x.json").code, 2);  // missing INPUT
}

// The front end runs each command's own program beside it: the commands that read point clouds
// load neither OpenCV nor gRPC, render no OpenCV, and `inkcell` alone (its --help) loads none of
// our libraries. inspect, demo, trajectory and execute read their command line in a program
// without OpenCV, gRPC, FCL or the EtherCAT stack, which executes the worker beside it
// (command_stage.h). Moved away from its commands (or
// workers), each says which program it could not run.
TEST_F(CliTest, EachCommandIsItsOwnProgramLinkingOnlyWhatItUses) {
  const std::string cli = INKCELL_CLI;
  const std::string dir = cli.substr(0, cli.rfind('/') + 1);
  auto libs = [&](const std::string& program) {
    const std::string list = P("ldd.txt");
    EXPECT_EQ(std::system(("ldd '" + program + "' > '" + list + "'").c_str()), 0) << program;
    return ReadFileToString(list).value_or("");
  };
  for (const char* c :
       {"simulate-scan", "scan", "plan", "trajectory", "render", "inspect", "demo"}) {
    const std::string l = libs(dir + "inkcell-" + c);
    EXPECT_EQ(l.find("libopencv"), std::string::npos) << c;
    EXPECT_EQ(l.find("libgrpc"), std::string::npos) << c;
    EXPECT_EQ(l.find("libprotobuf"), std::string::npos) << c;
    EXPECT_EQ(l.find("libabsl"), std::string::npos) << c;  // linked statically: a faster start
  }
  EXPECT_NE(libs(dir + "inkcell-inspect-worker").find("libopencv_dnn"), std::string::npos);
  EXPECT_NE(libs(dir + "inkcell-demo-worker").find("libgrpc"), std::string::npos);
  const std::string front = libs(cli);
  EXPECT_EQ(front.find("libabsl"), std::string::npos) << front;
  EXPECT_EQ(front.find("libopencv"), std::string::npos) << front;

  ASSERT_EQ(std::system(("cp '" + cli + "' '" + P("inkcell") + "'").c_str()), 0);
  const std::string alone = P("inkcell");
  const int status =
      std::system((alone + " plan --help > /dev/null 2> '" + P("err") + "'").c_str());
  EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 1);
  const std::string err = ReadFileToString(P("err")).value_or("");
  EXPECT_EQ(err.rfind("inkcell plan: cannot run ", 0), 0u) << err;
  EXPECT_NE(err.find(std::filesystem::canonical(dir_).string() + "/inkcell-plan: "),
            std::string::npos)
      << err;
  EXPECT_EQ(std::system((alone + " --help > /dev/null").c_str()), 0);  // needs no command

  // The first program alone: its help and usage errors need no worker; the work does.
  ASSERT_EQ(std::system(("cp '" + dir + "inkcell-inspect' '" + P("inkcell-inspect") + "'").c_str()),
            0);
  const std::string first = P("inkcell-inspect");
  EXPECT_EQ(std::system((first + " --help > /dev/null").c_str()), 0);
  int s = std::system((first + " --bogus 2> /dev/null").c_str());
  EXPECT_EQ(WIFEXITED(s) ? WEXITSTATUS(s) : -1, 2);
  s = std::system(
      (first + " --before b.png --after a.png --out r.json 2> '" + P("err") + "'").c_str());
  EXPECT_EQ(WIFEXITED(s) ? WEXITSTATUS(s) : -1, 1);
  const std::string no_worker = ReadFileToString(P("err")).value_or("");
  EXPECT_NE(no_worker.find("inkcell inspect: cannot run " +
                           std::filesystem::canonical(dir_).string() + "/inkcell-inspect-worker: "),
            std::string::npos)
      << no_worker;
}

// A wrong command line runs nothing: exit 2 and one line on stderr naming the flag.
TEST_F(CliTest, UsageErrorsAreOneLineAndExitTwo) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"scan " + P("in.ply") + " --out " + P("s.json") + " --seed 3",
       "inkcell scan: unknown flag --seed"},  // simulate-scan's flag, not scan's
      {"scan " + P("in.ply") + " --out", "inkcell scan: --out needs a value"},
      {"scan " + P("in.ply"), "inkcell scan: --out is required"},
      {"simulate-scan --out " + P("b") + " --points abc",
       "inkcell simulate-scan: --points: 'abc' is not a valid integer"},
      {"simulate-scan --out " + P("b") + " --seed -1",
       "inkcell simulate-scan: --seed: '-1' is not a valid integer >= 0"},
      {"simulate-scan --out " + P("b") + " --radius nan",
       "inkcell simulate-scan: --radius: 'nan' is not a finite number"},
      {"render --out " + P("r") + " --shift-x inf",
       "inkcell render: --shift-x: 'inf' is not a finite number"},
      {"demo --balls many", "inkcell demo: --balls: 'many' is not a valid integer"},
      {"demo --balls -1", "inkcell demo: --balls -1 is outside 1–50"},
      {"demo --log-format xml", "inkcell demo: --log-format: 'xml' is not text or json"},
      {"execute --trajectory " + P("t.csv"), "inkcell execute: --bus is required"},
  };
  for (const auto& [args, message] : cases) {
    const Result r = Run(args);
    EXPECT_EQ(r.code, 2) << args << "\n" << r.err;
    EXPECT_EQ(r.err.rfind(message, 0), 0u) << args << "\n" << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << "\n" << r.err;
    EXPECT_FALSE(Exists("b.ply")) << args;
  }
  // --help explains every flag the command takes, with its default.
  const Result help = Run("simulate-scan --help");
  EXPECT_NE(help.out.find("--units STRING\n      units of the PLY file: mm or m (the truth is "
                          "always mm) (default: \"mm\")"),
            std::string::npos)
      << help.out;
  EXPECT_NE(help.out.find("example:\n  inkcell simulate-scan"), std::string::npos) << help.out;
}

TEST_F(CliTest, SimulateThenScanMatchesTheTruth) {
  ASSERT_EQ(Run("simulate-scan --out " + P("ball") + " --seed 4 --points 200000 --logos 1").code,
            0);
  ASSERT_TRUE(Exists("ball.ply"));
  auto truth = sim::TruthFromJson(ReadFileToString(P("ball.truth.json")).value());
  ASSERT_TRUE(truth.ok()) << truth.status();
  Result r = Run("scan " + P("ball.ply") + " --out " + P("scan.json") + " --groove-out " +
                 P("groove.ply"));
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = Json("scan.json");
  EXPECT_EQ(j["units"], "mm");
  EXPECT_EQ(j["units_detected"], "mm");
  auto c = Vector3FromJson(j["sphere"]["center"], "center");
  ASSERT_TRUE(c.ok());
  EXPECT_LT((*c - truth->center_mm).norm(), 0.05);
  EXPECT_NEAR(j["sphere"]["radius"].get<double>(), truth->radius_mm, 0.1);
  EXPECT_GT(j["sphere"]["inlier_ratio"].get<double>(), 0.5);
  auto T = IsometryFromJson(j["T_S_B"], "T_S_B");
  ASSERT_TRUE(T.ok()) << T.status();
  EXPECT_GT(std::abs(T->linear().col(0).dot(truth->T_S_B.linear().col(0))),
            std::cos(0.2 * std::numbers::pi / 180.0));
  for (const char* k : {"input", "after_voxel", "after_outliers", "groove_points"}) {
    EXPECT_GT(j["counts"][k].get<double>(), 0) << k;
  }
  EXPECT_TRUE(j["timings_ms"].contains("total"));
  EXPECT_TRUE(Exists("groove.ply"));
}

TEST_F(CliTest, MetresAreDetectedAndReportedInMillimetres) {
  ASSERT_EQ(Run("simulate-scan --out " + P("m") + " --units m --points 100000").code, 0);
  Result r = Run("scan " + P("m.ply") + " --out " + P("scan.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = Json("scan.json");
  EXPECT_EQ(j["units_detected"], "m");
  EXPECT_NEAR(j["sphere"]["radius"].get<double>(), 110.25, 0.1);
  // Told it is millimetres, it refuses and says why.
  r = Run("scan " + P("m.ply") + " --units mm --out " + P("bad.json"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("radius"), std::string::npos) << r.err;
  EXPECT_FALSE(Exists("bad.json"));
}

TEST_F(CliTest, BadInputFailsWithOneLineAndWritesNothing) {
  Result r = Run("scan " + P("missing.ply") + " --out " + P("out.json"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("missing.ply"), std::string::npos);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(Exists("out.json"));
  std::ofstream(P("trunc.ply")) << "ply\nformat binary_little_endian 1.0\nelement vertex 1000\n"
                                   "property float x\nproperty float y\nproperty float z\n"
                                   "end_header\n0123456789";
  r = Run("plan " + P("trunc.ply") + " --out " + P("plan.json"));
  EXPECT_EQ(r.code, 1);
  EXPECT_FALSE(Exists("plan.json"));
  r = Run("scan " + P("trunc.ply") + " --out " + P("out.json") + " --recipe nosuch");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("nosuch"), std::string::npos) << r.err;
}

TEST_F(CliTest, PlanWithCalibrationWritesRobotPoses) {
  ASSERT_EQ(Run("simulate-scan --out " + P("ball") + " --seed 8 --points 250000").code, 0);
  // Ten pairs from a known T_W_S with 0.05 mm noise; pair 6 is corrupted by 5 mm.
  Eigen::Isometry3d T_W_S = Eigen::Isometry3d::Identity();
  T_W_S.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  T_W_S.translation() = Eigen::Vector3d(450, -120, 300);
  Rng rng(3);
  std::ostringstream csv;
  csv << "x_s,y_s,z_s,x_w,y_w,z_w\n";
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector3d s(rng.Uniform(-200, 200), rng.Uniform(-200, 200), rng.Uniform(300, 600));
    Eigen::Vector3d w = T_W_S * s;
    w += 0.05 * Eigen::Vector3d(rng.Gaussian(), rng.Gaussian(), rng.Gaussian());
    if (i == 6) w.x() += 5.0;
    csv << s.x() << "," << s.y() << "," << s.z() << "," << w.x() << "," << w.y() << "," << w.z()
        << "\n";
  }
  std::ofstream(P("pairs.csv")) << csv.str();
  Result r = Run("plan " + P("ball.ply") + " --out " + P("plan.json") + " --calibration " +
                 P("pairs.csv") + " --preview " + P("plan.png") + " --ply " + P("plan.ply"));
  ASSERT_EQ(r.code, 0) << r.err;
  nlohmann::json j = Json("plan.json");
  EXPECT_EQ(j["units"], "mm");
  EXPECT_EQ(j["frame"], "scan");
  // The self-check passed and says so.
  EXPECT_NE(r.out.find("% of the detected groove network, "), std::string::npos) << r.out;
  EXPECT_EQ(j["complete"], true);
  EXPECT_FALSE(j.contains("incomplete_reason"));
  EXPECT_GE(j["coverage"]["fraction"].get<double>(), j["coverage"]["min_plan_coverage"]);
  EXPECT_TRUE(j["junctions"].is_array());
  ASSERT_EQ(j["curves"].size(), 3u);
  EXPECT_EQ(j["curves"][0]["name"], "ring-1");
  EXPECT_EQ(j["curves"][0]["closed"], true);
  EXPECT_EQ(j["calibration"]["rejected"], nlohmann::json::array({6}));
  EXPECT_LT(j["calibration"]["rms_mm"].get<double>(), 0.12);
  auto T = IsometryFromJson(j["T_W_S"], "T_W_S");
  ASSERT_TRUE(T.ok()) << T.status();
  EXPECT_LT((T->translation() - T_W_S.translation()).norm(), 0.3);
  // The first robot pose is the first scan-frame point mapped by T_W_S, tool z along −normal.
  auto p_S = Vector3FromJson(j["curves"][0]["points"][0], "p");
  auto n_S = Vector3FromJson(j["curves"][0]["normals"][0], "n");
  ASSERT_TRUE(p_S.ok() && n_S.ok());
  const nlohmann::json& pose = j["curves"][0]["poses_W"][0];
  const Eigen::Vector3d p_W(pose[0], pose[1], pose[2]);
  EXPECT_LT((p_W - *T * *p_S).norm(), 1e-3);
  const Eigen::Quaterniond q(pose[3].get<double>(), pose[4].get<double>(), pose[5].get<double>(),
                             pose[6].get<double>());
  EXPECT_GT((q * Eigen::Vector3d::UnitZ()).dot(-(T->linear() * *n_S)), 0.9999);
  // Points are ≤ 1 mm apart.
  for (const auto& c : j["curves"]) {
    for (std::size_t i = 1; i < c["points"].size(); ++i) {
      const Eigen::Vector3d a(c["points"][i - 1][0], c["points"][i - 1][1], c["points"][i - 1][2]);
      const Eigen::Vector3d b(c["points"][i][0], c["points"][i][1], c["points"][i][2]);
      ASSERT_LE((a - b).norm(), 1.0);
    }
  }
  EXPECT_EQ(j["transitions"].size(), 2u);
  const std::string png = ReadFileToString(P("plan.png")).value_or("");
  EXPECT_EQ(png.substr(0, 4), "\x89PNG");
  EXPECT_TRUE(Exists("plan.ply"));
}

TEST_F(CliTest, TrajectoryFromAPlanInTheDefaultCell) {
  ASSERT_EQ(Run("simulate-scan --out " + P("ball") + " --on-holder --seed 2 --points 200000").code,
            0);
  ASSERT_EQ(Run("plan " + P("ball.ply") + " --out " + P("plan.json")).code, 0);
  Result r = Run("trajectory --plan " + P("plan.json") + " --out " + P("traj.csv") + " --report " +
                 P("report.json") + " --plot " + P("traj.png"));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string csv = ReadFileToString(P("traj.csv")).value_or("");
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "t,q1,q2,q3,q4,q5,q6,q7,valve");
  nlohmann::json j = Json("report.json");
  for (const char* k :
       {"cycle_time_s", "inked_length_mm", "ink_speed_mm_s", "max_vel_ratio", "max_acc_ratio"}) {
    EXPECT_TRUE(j.contains(k)) << k;
  }
  EXPECT_EQ(j["limits"]["vel"].size(), 7u);
  EXPECT_EQ(j["limits"]["acc"].size(), 7u);
  EXPECT_LE(j["max_vel_ratio"].get<double>(), 1.0);
  EXPECT_LE(j["max_acc_ratio"].get<double>(), 1.0);
  EXPECT_LE(j["max_jerk_ratio"].get<double>(), 1.0);
  EXPECT_GT(j["jerk_window_s"].get<double>(), 0.0);
  ASSERT_EQ(j["limits"]["jerk"].size(), 7u);
  ASSERT_EQ(j["max_jerk"].size(), 7u);
  {
    // The reported peak jerk is the one the written samples have: third differences over one
    // cycle of traj.csv itself (its 9 decimals move a third difference by at most 4 rad/s³).
    std::vector<std::array<double, 7>> q;
    std::istringstream lines(csv.substr(csv.find('\n') + 1));
    for (std::string line; std::getline(lines, line);) {
      std::array<double, 8> v{};
      ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &v[0], &v[1], &v[2],
                            &v[3], &v[4], &v[5], &v[6], &v[7]),
                8)
          << line;
      q.push_back({v[1], v[2], v[3], v[4], v[5], v[6], v[7]});
    }
    const double dt = j["bus_cycle_s"].get<double>();
    ASSERT_GT(q.size(), 3u);
    for (int a = 0; a < 7; ++a) {
      double peak = 0;
      for (std::size_t k = 3; k < q.size(); ++k) {
        const double d3 = q[k][a] - 3 * q[k - 1][a] + 3 * q[k - 2][a] - q[k - 3][a];
        peak = std::max(peak, std::abs(d3) / (dt * dt * dt));
      }
      EXPECT_NEAR(peak, j["max_jerk"][a].get<double>(), 4.5) << "axis " << a;
      EXPECT_LE(peak, j["limits"]["jerk"][a].get<double>() + 4.5) << "axis " << a;
    }
  }
  EXPECT_LE(j["cycle_time_s"].get<double>(), 1.15 * j["lower_bound_s"].get<double>());
  EXPECT_EQ(ReadFileToString(P("traj.png")).value_or("").substr(0, 4), "\x89PNG");
  // A scan that was not made in this cell (random pose) is refused, and nothing is written.
  // 300 k points: a 100 k-point scan is sparse enough that the plan can come out incomplete
  // (and is then refused before the holder check this is about).
  ASSERT_EQ(Run("simulate-scan --out " + P("far") + " --seed 3 --points 300000").code, 0);
  ASSERT_EQ(Run("plan " + P("far.ply") + " --out " + P("far.json")).code, 0);
  r = Run("trajectory --plan " + P("far.json") + " --out " + P("far.csv"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("holder"), std::string::npos) << r.err;
  EXPECT_FALSE(Exists("far.csv"));
  r = Run("trajectory --plan " + P("missing.json") + " --out " + P("x.csv"));
  EXPECT_EQ(r.code, 1);
}

// The plan's self-check end to end: a ball whose holder cap (60°) hides part of a seam.
TEST_F(CliTest, IncompletePlanIsRefusedWrittenOnlyWhenAllowedAndNeverBecomesATrajectory) {
  ASSERT_EQ(
      Run("simulate-scan --out " + P("capped") + " --on-holder --holder-cap 60 --seed 2").code, 0);
  Result r = Run("plan " + P("capped.ply") + " --out " + P("plan.json") + " --ply " +
                 P("plan.ply") + " --preview " + P("plan.png"));
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_EQ(r.err.rfind("inkcell plan: incomplete: plan covers ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("of the detected groove network (minimum 99.0 %)"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("S ("), std::string::npos) << r.err;  // where, in the scan frame
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(Exists("plan.json"));
  EXPECT_FALSE(Exists("plan.ply"));
  // The preview is the diagnosis: written anyway.
  EXPECT_EQ(ReadFileToString(P("plan.png")).value_or("").substr(0, 4), "\x89PNG");

  r = Run("plan " + P("capped.ply") + " --out " + P("plan.json") + " --allow-incomplete --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_EQ(r.err.rfind("inkcell plan: warning: incomplete plan written to ", 0), 0u) << r.err;
  nlohmann::json j = Json("plan.json");
  EXPECT_EQ(j["complete"], false);
  EXPECT_NE(j["incomplete_reason"].get<std::string>().find("plan covers "), std::string::npos);
  const nlohmann::json& cov = j["coverage"];
  EXPECT_DOUBLE_EQ(cov["min_plan_coverage"].get<double>(), 0.99);
  EXPECT_GE(cov["fraction"].get<double>(), 0.0);
  EXPECT_LE(cov["fraction"].get<double>(), 1.0);
  ASSERT_FALSE(cov["uncovered"].empty());
  auto T_S_B = IsometryFromJson(j["T_S_B"], "T_S_B");
  ASSERT_TRUE(T_S_B.ok()) << T_S_B.status();
  double sum = 0;
  int missed = 0;  // the hidden seam: groove floor no ink reaches, or a gap in a curve
  for (const nlohmann::json& u : cov["uncovered"]) {
    // Every kind plan.json documents (README) may be listed; the seam must be among them.
    EXPECT_TRUE(u["kind"] == "groove" || u["kind"] == "gap" || u["kind"] == "off_floor" ||
                u["kind"] == "off_centre")
        << u.dump();
    missed += u["kind"] == "groove" || u["kind"] == "gap" ? 1 : 0;
    sum += u["length_mm"].get<double>();
    for (const char* where : {"start", "end", "centre"}) {
      auto b = Vector3FromJson(u[std::string(where) + "_B"], where);
      auto s = Vector3FromJson(u[std::string(where) + "_S"], where);
      ASSERT_TRUE(b.ok() && s.ok()) << u.dump();
      EXPECT_LT((*T_S_B * *b - *s).norm(), 1e-3) << where;
    }
  }
  EXPECT_GT(missed, 0) << cov.dump();
  EXPECT_NEAR(cov["uncovered_length_mm"].get<double>(), sum, 1e-6 * (1 + sum));
  ASSERT_TRUE(j["junctions"].is_array());
  for (const nlohmann::json& x : j["junctions"]) {
    for (const char* k : {"position_B", "position_S", "grooves", "resolution"}) {
      EXPECT_TRUE(x.contains(k)) << k;
    }
  }

  // Downstream refuses it, whatever else the file holds, and writes nothing.
  r = Run("trajectory --plan " + P("plan.json") + " --out " + P("traj.csv"));
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err.rfind("inkcell trajectory: plan is incomplete: plan covers ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("re-plan; it must not be inked"), std::string::npos) << r.err;
  EXPECT_FALSE(Exists("traj.csv"));
  // A "complete" that is not a boolean is malformed, not complete.
  j["complete"] = "yes";
  std::ofstream(P("odd.json")) << j.dump();
  r = Run("trajectory --plan " + P("odd.json") + " --out " + P("traj.csv"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("'complete' must be true or false"), std::string::npos) << r.err;
  EXPECT_FALSE(Exists("traj.csv"));
}

TEST_F(CliTest, CollinearCalibrationIsRefused) {
  ASSERT_EQ(Run("simulate-scan --out " + P("ball") + " --points 50000").code, 0);
  std::ofstream(P("pairs.csv")) << "x_s,y_s,z_s,x_w,y_w,z_w\n0,0,0,1,1,1\n1,1,1,2,2,2\n"
                                   "2,2,2,3,3,3\n3,3,3,4,4,4\n";
  Result r = Run("plan " + P("ball.ply") + " --out " + P("plan.json") + " --calibration " +
                 P("pairs.csv"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("collinear"), std::string::npos) << r.err;
  EXPECT_FALSE(Exists("plan.json"));
}

// The README's main job: the whole cell as processes (in-memory bus here, on virtual time; the
// veth bus is covered by cell_veth_test), one ball to PASSED, the JSON summary last. With
// --log-format json its events and the services' logs are JSON lines, the ball named in each.
TEST_F(CliTest, DemoRunsOneBallThroughTheCellAndEndsWithJson) {
  Result r = Run("demo --balls 1 --bus in-memory --log-format json --workdir " + P("demo"));
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  {
    std::vector<std::string> states;
    std::istringstream lines(r.out);
    for (std::string line; std::getline(lines, line);) {
      if (line.rfind("{\"time\":", 0) != 0) continue;
      const nlohmann::json e = nlohmann::json::parse(line);
      EXPECT_EQ(e["service"], "inkcell demo") << line;
      EXPECT_TRUE(absl::StartsWith(e["ball_id"].get<std::string>(), "ball-")) << line;
      states.push_back(e["msg"].get<std::string>());
    }
    ASSERT_GE(states.size(), 3u) << r.out;
    EXPECT_TRUE(absl::StartsWith(states[0], "generated, paper pattern")) << states[0];
    EXPECT_TRUE(absl::StartsWith(states[1], "submitted as job J-")) << states[1];
    EXPECT_EQ(states.back(), "PASSED") << r.out;
    // The job service's log: JSON lines, its "job created" naming the ball.
    std::ifstream jobd(P("demo") + "/logs/inkcell-jobd.log");
    bool created = false;
    for (std::string line; std::getline(jobd, line);) {
      if (line.rfind('{', 0) != 0) continue;  // "listening on" is for the cell, not a log line
      const nlohmann::json e = nlohmann::json::parse(line);
      if (e.value("msg", "") == "job created") {
        created = absl::StartsWith(e.value("ball_id", ""), "ball-");
      }
    }
    EXPECT_TRUE(created);
  }
  const std::string last = r.out.substr(r.out.rfind('\n', r.out.size() - 2) + 1);
  nlohmann::json j = nlohmann::json::parse(last);
  EXPECT_EQ(j["balls"], 1);
  EXPECT_EQ(j["passed"], 1);
  EXPECT_EQ(j["failed"], 0);
  EXPECT_GE(j["coverage_mean"].get<double>(), 0.95);
  EXPECT_LE(j["overflow_mean"].get<double>(), 0.05);
  EXPECT_GT(j["cycle_time_mean_s"].get<double>(), 5.0);
  EXPECT_EQ(j["bus"], "in-memory");
  EXPECT_NE(r.out.find("in-memory (as asked)"), std::string::npos) << r.out;
  EXPECT_TRUE(Exists("demo/jobs.db"));
  EXPECT_NE(r.out.find("inspection overlay: "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("plan preview: "), std::string::npos) << r.out;
  // The job's record splits the robot's time: its park moves are the trajectory's own (its
  // report.json), the inking is the trajectory without them, and inking + overhead is the
  // robot's time for the ball, here the execution on the bus's virtual clock.
  ASSERT_EQ(j["per_ball"].size(), 1u) << last;
  const nlohmann::json& b = j["per_ball"][0];
  const std::string report_path = P("demo") + "/data/motion/trajectories/" +
                                  b["trajectory_id"].get<std::string>() + "/report.json";
  std::ifstream report_file(report_path);
  ASSERT_TRUE(report_file.good()) << report_path;
  const nlohmann::json rep = nlohmann::json::parse(report_file);
  EXPECT_GT(rep["park_in_s"].get<double>(), 0.0);
  EXPECT_GT(rep["park_out_s"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(b["park_in_s"].get<double>(), rep["park_in_s"].get<double>());
  EXPECT_DOUBLE_EQ(b["park_out_s"].get<double>(), rep["park_out_s"].get<double>());
  EXPECT_NEAR(b["inking_s"].get<double>(),
              rep["cycle_time_s"].get<double>() - rep["park_in_s"].get<double>() -
                  rep["park_out_s"].get<double>(),
              1e-9);
  EXPECT_DOUBLE_EQ(b["robot_time_s"].get<double>(), b["execution_bus_s"].get<double>());
  EXPECT_NEAR(b["inking_s"].get<double>() + b["overhead_s"].get<double>(),
              b["robot_time_s"].get<double>(), 1e-9);
  // The overhead holds at least the park moves, which the inking no longer hides.
  EXPECT_GE(b["overhead_s"].get<double>(),
            rep["park_in_s"].get<double>() + rep["park_out_s"].get<double>());
  EXPECT_NE(r.out.find("park moves "), std::string::npos) << r.out;
}

}  // namespace
}  // namespace inkcell
