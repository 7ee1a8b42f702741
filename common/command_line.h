// CommandLine: how every inkcell program reads its command line, over Abseil flags. A program's
// flags are ABSL_FLAGs (read with absl::GetFlag); a CommandLine names the ones this program, or
// this `inkcell` subcommand, takes, sets them from argv (and from `--config FILE` where taken)
// through Abseil's own value parsing (absl::CommandLineFlag::ParseFrom), and prints --help from
// Abseil's flag registry: the program's usage message, then every flag it takes with its help and
// default.
//
// Flags are written as documented, with dashes (--data-dir). Abseil names are identifiers, so the
// ABSL_FLAG is data_dir (--data_dir is accepted too). Forms: --name=VALUE, --name VALUE, and for
// a bool --name or --name=true|false; a std::vector<std::string> flag takes A,B,... and adds to
// its list when given again; "--" ends the flags. --help or -h anywhere before "--" asks
// for the help. Every error is one line, INVALID_ARGUMENT, naming the flag: an unknown flag (or
// one this command does not take), a missing value, a value Abseil does not parse ("--port: 'abc'
// is not a valid integer", "--balls: '-1' is not a valid integer >= 0" for an unsigned flag), a
// number that is not finite (NaN, inf), a required flag or positional argument missing, one
// argument too many.
//
// absl::ParseCommandLine itself is not used: Debian 12's Abseil (20220623) exits with status 1 on
// --help and on every error, prints some errors on two lines, accepts NaN for a double and knows
// no dashed names; inkcell's programs exit 0 on --help and 2 on a wrong command line.
//
// Flags are process-wide: a default that differs between the commands of one binary is set with
// absl::SetFlag before Parse, and --help shows the value a flag has when Parse begins.
//
//   ABSL_FLAG(std::string, data_dir, "inkcell-data", "where results are written");
//   int main(int argc, char** argv) {
//     inkcell::CommandLine cl("inkcell-thing",
//                             "usage: inkcell-thing [flags]\n\nDoes the thing.\n\n"
//                             "example:\n  inkcell-thing --data-dir /var/lib/inkcell\n");
//     cl.TakeFlagsDefinedIn(__FILE__);
//     if (std::optional<int> exit = cl.ParseForMain(argc, argv)) return *exit;  // --help: 0, bad:
//     2 const std::string dir = absl::GetFlag(FLAGS_data_dir);
//   }
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "absl/flags/commandlineflag.h"
#include "absl/flags/flag.h"
#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace inkcell {

/// `text` as lines of at most `width` characters (a longer word stays whole), each after
/// `indent`, each ending in a newline: for usage messages and flag help.
std::string WrapText(absl::string_view text, std::size_t width = 92, absl::string_view indent = "");

class CommandLine {
 public:
  /// `program` starts error lines ("inkcell-scand", "inkcell scan"); `usage` is the program
  /// usage message --help prints first: a synopsis, what the program is for and an example.
  CommandLine(std::string program, std::string usage);

  /// Takes every ABSL_FLAG defined in `file` (pass __FILE__), in name order.
  CommandLine& TakeFlagsDefinedIn(absl::string_view file);
  /// Takes one flag (one shared by several programs or commands); `help`, when given, replaces
  /// the flag's own help in this command's --help.
  template <typename T>
  CommandLine& Take(const absl::Flag<T>& flag, std::string help = "") {
    return TakeNamed(absl::GetFlagReflectionHandle(flag).Name(), std::move(help));
  }
  /// Like Take, by the flag's Abseil name.
  CommandLine& TakeNamed(absl::string_view name, std::string help = "");
  /// A taken flag that must be given.
  template <typename T>
  CommandLine& Require(const absl::Flag<T>& flag) {
    return RequireNamed(absl::GetFlagReflectionHandle(flag).Name());
  }
  CommandLine& RequireNamed(absl::string_view name);
  /// `min`..`max` positional arguments, called `name` in --help and errors.
  CommandLine& TakePositional(std::string name, std::string help, int min, int max);
  /// `--config FILE`: a JSON object of flag values whose keys are flag names as on the command
  /// line ({"listen": "0.0.0.0:7001", "workers": 4}); the command line overrides it. A key this
  /// command does not take is an error, as is a missing or unreadable file.
  CommandLine& TakeConfigFile();

  /// Sets the taken flags from argv[1..] (argv[0] is the program or subcommand name).
  absl::Status Parse(int argc, const char* const* argv);
  /// Parse for main(): nullopt to carry on; 0 after printing Help() on stdout for --help; 2 after
  /// printing "PROGRAM: message (see --help)" on stderr for a wrong command line.
  std::optional<int> ParseForMain(int argc, const char* const* argv);

  bool help() const { return help_; }
  const std::vector<std::string>& positional() const { return positional_; }
  /// True when Parse set the flag (command line or --config).
  template <typename T>
  bool Given(const absl::Flag<T>& flag) const {
    return GivenNamed(absl::GetFlagReflectionHandle(flag).Name());
  }
  bool GivenNamed(absl::string_view name) const;

  /// The usage message, then every taken flag: --name TYPE, its help, its default.
  std::string Help() const;
  const std::string& program() const { return program_; }

 private:
  struct Taken {
    absl::CommandLineFlag* flag;
    std::string name;  // as written: dashes
    std::string help;  // empty: the flag's own
    bool required = false;
    bool given = false;
    std::string default_text = {};
  };
  Taken* Find(absl::string_view written);
  absl::Status Set(Taken& taken, absl::string_view value, absl::string_view where);
  absl::Status ApplyConfigFile(const std::string& path);

  std::string program_, usage_;
  std::vector<Taken> flags_;
  std::string positional_name_, positional_help_;
  int positional_min_ = 0, positional_max_ = 0;
  bool config_ = false;
  bool help_ = false;
  bool parsed_ = false;
  std::vector<std::string> positional_;
};

}  // namespace inkcell
