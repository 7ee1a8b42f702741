// `inkcell trajectory` as a process: an ink speed too slow, negative or not finite is refused
// with exit 1 and one line naming --ink-speed (1e-6 mm/s used to size ~1e11 samples and abort),
// and a plan that is fine at a real speed is planned.
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "gtest/gtest.h"
#include "tests/arc_plan.h"

namespace inkcell {
namespace {

namespace fs = std::filesystem;

struct Result {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

Result RunCli(const std::string& args) {
  Result r;
  FILE* p = ::popen((std::string(INKCELL_CLI) + " " + args + " 2>&1").c_str(), "r");
  if (p == nullptr) return r;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p)) r.output += buf;
  const int rc = ::pclose(p);
  r.exit_code = WIFEXITED(rc) ? WEXITSTATUS(rc) : 128 + WTERMSIG(rc);
  return r;
}

std::string WriteArcPlan(const fs::path& dir) {
  const std::string path = (dir / "plan.json").string();
  EXPECT_TRUE(testing::WriteArcPlan(path).ok());
  return path;
}

TEST(CliTrajectoryTest, TooSlowOrNonFiniteInkSpeedExitsOneNamingTheFlag) {
  const fs::path dir = fs::path(::testing::TempDir()) / "cli_trajectory_ink";
  fs::remove_all(dir);  // a traj.csv left by an earlier run would hide a half-written one
  fs::create_directories(dir);
  const std::string plan = WriteArcPlan(dir);
  const std::string out = (dir / "traj.csv").string();
  for (const char* speed : {"0.000001", "0.5", "-3", "1e-300"}) {
    const Result r =
        RunCli("trajectory --quiet --plan " + plan + " --out " + out + " --ink-speed " + speed);
    EXPECT_EQ(r.exit_code, 1) << speed << ": " << r.output;
    EXPECT_EQ(r.output.rfind("inkcell trajectory: --ink-speed: ", 0), 0u) << r.output;
    EXPECT_FALSE(fs::exists(out)) << speed;
  }
  // NaN and inf do not even parse as a number.
  for (const char* speed : {"nan", "inf"}) {
    const Result r =
        RunCli("trajectory --quiet --plan " + plan + " --out " + out + " --ink-speed " + speed);
    EXPECT_NE(r.exit_code, 0) << r.output;
    EXPECT_LT(r.exit_code, 128) << r.output;  // not a signal
    EXPECT_NE(r.output.find("--ink-speed"), std::string::npos) << r.output;
  }
  const Result ok =
      RunCli("trajectory --quiet --plan " + plan + " --out " + out + " --ink-speed 50");
  EXPECT_EQ(ok.exit_code, 0) << ok.output;
  EXPECT_TRUE(fs::exists(out));
}

}  // namespace
}  // namespace inkcell
