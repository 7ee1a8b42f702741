// CommandLine over Abseil flags: the forms, dashed names, --config with the command line on top,
// the one-line errors (unknown or not-taken flag, missing value, bad number, negative count, NaN,
// missing required flag or positional, one argument too many), --help with every taken flag and
// its default, and per-command defaults set before Parse.
#include "common/command_line.h"

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/flags/reflection.h"
#include "absl/strings/match.h"
#include "gtest/gtest.h"

ABSL_FLAG(int, port, 7001, "port to use");
ABSL_FLAG(std::string, data_dir, "inkcell-data", "where the data is");
ABSL_FLAG(double, ratio, 0.5, "a ratio");
ABSL_FLAG(std::uint64_t, balls, 3, "how many balls");
ABSL_FLAG(bool, quiet, false, "print less");
ABSL_FLAG(std::string, other, "", "a flag no command here takes by file");
ABSL_FLAG(std::vector<std::string>, fault, {}, "faults to inject");

namespace inkcell {
namespace {

absl::Status Parse(CommandLine& cl, std::vector<const char*> args) {
  args.insert(args.begin(), "prog");
  return cl.Parse(static_cast<int>(args.size()), args.data());
}

CommandLine Prog() {
  CommandLine cl("prog", "usage: prog [flags]\n\nDoes a thing.\n\nexample:\n  prog --port 1\n");
  cl.Take(FLAGS_port).Take(FLAGS_data_dir).Take(FLAGS_ratio).Take(FLAGS_balls).Take(FLAGS_quiet);
  return cl;
}

TEST(CommandLineTest, FormsAndDashedNames) {
  absl::FlagSaver saver;
  CommandLine cl = Prog();
  ASSERT_TRUE(
      Parse(cl, {"--port", "5", "--data-dir=/d", "--ratio=0.25", "--quiet", "--balls", "9"}).ok());
  EXPECT_EQ(absl::GetFlag(FLAGS_port), 5);
  EXPECT_EQ(absl::GetFlag(FLAGS_data_dir), "/d");
  EXPECT_EQ(absl::GetFlag(FLAGS_ratio), 0.25);
  EXPECT_EQ(absl::GetFlag(FLAGS_balls), 9u);
  EXPECT_TRUE(absl::GetFlag(FLAGS_quiet));
  EXPECT_TRUE(cl.Given(FLAGS_port));
  ASSERT_TRUE(Parse(cl, {"--data_dir", "/e", "--quiet=false"}).ok());
  EXPECT_EQ(absl::GetFlag(FLAGS_data_dir), "/e");
  EXPECT_FALSE(absl::GetFlag(FLAGS_quiet));
  EXPECT_FALSE(cl.Given(FLAGS_port));
}

TEST(CommandLineTest, ErrorsAreOneLineAndNameTheFlag) {
  absl::FlagSaver saver;
  const std::vector<std::pair<std::vector<const char*>, std::string>> cases = {
      {{"--nope"}, "unknown flag --nope"},
      {{"--other", "x"}, "unknown flag --other"},  // defined, but not taken
      {{"--port"}, "--port needs a value"},
      {{"--port", "abc"}, "--port: 'abc' is not a valid integer"},
      {{"--port=99999999999"}, "--port: '99999999999' is not a valid integer"},
      {{"--balls", "-1"}, "--balls: '-1' is not a valid integer >= 0"},
      {{"--ratio", "nan"}, "--ratio: 'nan' is not a finite number"},
      {{"--ratio=inf"}, "--ratio: 'inf' is not a finite number"},
      {{"--ratio", "1e400"}, "--ratio: '1e400' is not a finite number"},
      {{"--quiet=maybe"}, "--quiet: 'maybe' is not a valid true or false"},
      {{"stray"}, "unexpected argument 'stray'"},
  };
  for (const auto& [args, message] : cases) {
    CommandLine cl = Prog();
    const absl::Status s = Parse(cl, args);
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << message;
    EXPECT_EQ(s.message(), message);
  }
  // A refused value leaves the flag as it was.
  CommandLine cl = Prog();
  EXPECT_FALSE(Parse(cl, {"--ratio", "nan"}).ok());
  EXPECT_EQ(absl::GetFlag(FLAGS_ratio), 0.5);
}

TEST(CommandLineTest, AListFlagGivenAgainAddsToItsList) {
  absl::FlagSaver saver;
  CommandLine cl("prog", "usage: prog\n");
  cl.Take(FLAGS_fault);
  ASSERT_TRUE(Parse(cl, {"--fault", "estop@5", "--fault=stall:2@9,delay:3@1"}).ok());
  EXPECT_EQ(absl::GetFlag(FLAGS_fault),
            (std::vector<std::string>{"estop@5", "stall:2@9", "delay:3@1"}));
  ASSERT_TRUE(Parse(cl, {"--fault", "estop@7"}).ok());  // a new command line starts a new list
  EXPECT_EQ(absl::GetFlag(FLAGS_fault), (std::vector<std::string>{"estop@7"}));
}

TEST(CommandLineTest, RequiredAndPositional) {
  absl::FlagSaver saver;
  CommandLine cl("prog", "usage: prog INPUT --data-dir DIR\n");
  cl.Require(FLAGS_data_dir).TakePositional("INPUT", "the input file", 1, 1);
  EXPECT_EQ(Parse(cl, {"in.ply"}).message(), "--data-dir is required");
  EXPECT_EQ(Parse(cl, {"--data-dir", "d"}).message(), "missing INPUT");
  EXPECT_EQ(Parse(cl, {"--data-dir", "d", "a", "b"}).message(), "unexpected argument 'b'");
  ASSERT_TRUE(Parse(cl, {"--data-dir", "d", "--", "--odd-name"}).ok());
  EXPECT_EQ(cl.positional(), std::vector<std::string>{"--odd-name"});
}

TEST(CommandLineTest, ConfigFileWithTheCommandLineOnTop) {
  absl::FlagSaver saver;
  const std::string config = ::testing::TempDir() + "/command_line_test.json";
  std::ofstream(config) << R"({"port": 7100, "data-dir": "/a", "ratio": 0.75, "quiet": true})";
  CommandLine cl = Prog();
  cl.TakeConfigFile();
  ASSERT_TRUE(Parse(cl, {"--config", config.c_str(), "--port=7200"}).ok());
  EXPECT_EQ(absl::GetFlag(FLAGS_port), 7200);
  EXPECT_EQ(absl::GetFlag(FLAGS_data_dir), "/a");
  EXPECT_EQ(absl::GetFlag(FLAGS_ratio), 0.75);
  EXPECT_TRUE(absl::GetFlag(FLAGS_quiet));

  std::ofstream(config) << R"({"other": "x"})";
  EXPECT_TRUE(
      absl::StrContains(Parse(cl, {"--config", config.c_str()}).message(), "unknown key 'other'"));
  std::ofstream(config) << R"({"ratio": "nan"})";
  EXPECT_TRUE(absl::StrContains(Parse(cl, {"--config", config.c_str()}).message(),
                                "--ratio: 'nan' is not a finite number"));
  EXPECT_EQ(Parse(cl, {"--config", "/nonexistent/x.json"}).code(),
            absl::StatusCode::kInvalidArgument);
  // Without TakeConfigFile, --config is a flag like any other: unknown.
  CommandLine plain = Prog();
  EXPECT_EQ(Parse(plain, {"--config", config.c_str()}).message(), "unknown flag --config");
}

TEST(CommandLineTest, HelpListsTheTakenFlagsWithTheDefaultsAtParse) {
  absl::FlagSaver saver;
  absl::SetFlag(&FLAGS_port, 7005);  // this program's default
  CommandLine cl = Prog();
  cl.Take(FLAGS_data_dir, "the directory this command writes");
  ASSERT_TRUE(Parse(cl, {"--port", "1", "--help"}).ok());
  EXPECT_TRUE(cl.help());
  const std::string help = cl.Help();
  EXPECT_TRUE(absl::StartsWith(help, "usage: prog [flags]\n\nDoes a thing.")) << help;
  EXPECT_TRUE(absl::StrContains(help, "--port INT\n      port to use (default: 7005)")) << help;
  EXPECT_TRUE(absl::StrContains(help,
                                "--data-dir STRING\n      the directory this command writes "
                                "(default: \"inkcell-data\")"))
      << help;
  EXPECT_TRUE(absl::StrContains(help, "--ratio NUMBER")) << help;
  EXPECT_TRUE(absl::StrContains(help, "--quiet\n      print less\n")) << help;
  EXPECT_FALSE(absl::StrContains(help, "--other")) << help;
}

TEST(CommandLineTest, TakesTheFlagsOfAFile) {
  absl::FlagSaver saver;
  CommandLine cl("prog", "usage: prog\n");
  cl.TakeFlagsDefinedIn(__FILE__);
  ASSERT_TRUE(Parse(cl, {"--other", "x", "--balls", "4"}).ok());
  EXPECT_EQ(absl::GetFlag(FLAGS_other), "x");
  const std::string help = cl.Help();
  // Name order.
  EXPECT_LT(help.find("--balls"), help.find("--data-dir")) << help;
  EXPECT_LT(help.find("--port"), help.find("--ratio")) << help;
}

}  // namespace
}  // namespace inkcell
