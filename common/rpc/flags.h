// Command-line flags for the daemons: --name VALUE or --name=VALUE, boolean --name, --help, and
// `--config FILE`: a JSON object whose keys are flag names ({"listen": "0.0.0.0:7001",
// "tls-cert": "/etc/inkcell/scand.pem"}); the command line overrides the file.
//
//   inkcell::rpc::FlagSet flags("inkcell-scand", "The scan service.");
//   std::string data_dir = "/var/lib/inkcell";
//   flags.AddString("data-dir", &data_dir, "where uploads and results are kept");
//   if (absl::Status s = flags.Parse(argc, argv); !s.ok()) { ...print s, exit 2... }
//   if (flags.help_requested()) { std::cout << flags.Help(); return 0; }
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace inkcell::rpc {

class FlagSet {
 public:
  FlagSet(std::string program, std::string description);

  void AddString(const std::string& name, std::string* out, const std::string& help);
  void AddInt(const std::string& name, int* out, const std::string& help);
  void AddUint64(const std::string& name, std::uint64_t* out, const std::string& help);
  void AddDouble(const std::string& name, double* out, const std::string& help);
  void AddBool(const std::string& name, bool* out, const std::string& help);

  /// Parses argv[1..]. INVALID_ARGUMENT naming the flag for an unknown flag, a missing or
  /// malformed value, or a bad --config file (NOT_FOUND when it does not exist).
  absl::Status Parse(int argc, const char* const* argv);
  /// True after Parse saw --help or -h.
  bool help_requested() const { return help_; }
  /// Usage text with every flag, its default and help.
  std::string Help() const;

 private:
  struct Flag {
    std::string name, help, kind, default_text;
    std::function<bool(const std::string&)> set;  // false when the value does not parse
  };
  Flag* Find(absl::string_view name);
  absl::Status Set(Flag& flag, const std::string& value, absl::string_view where);
  absl::Status ApplyConfigFile(const std::string& path);

  std::string program_, description_;
  std::vector<Flag> flags_;
  bool help_ = false;
};

}  // namespace inkcell::rpc
