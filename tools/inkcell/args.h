// A small command-line parser for the `inkcell` subcommands: --name VALUE / --name=VALUE options,
// boolean --flags, positional arguments, and generated --help text.
//
//   inkcell::cli::Args args("inkcell scan INPUT --out scan.json", "Fits the ball and ...");
//   std::string out;
//   args.AddString("out", &out, "output JSON path", /*required=*/true);
//   if (int rc = args.Parse(argc, argv); rc >= 0) return rc;   // --help or an error
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace inkcell::cli {

class Args {
 public:
  /// `usage` is the synopsis line, `description` one or more sentences printed under it.
  Args(std::string usage, std::string description);

  void AddString(const std::string& name, std::string* out, const std::string& help,
                 bool required = false);
  void AddDouble(const std::string& name, double* out, const std::string& help);
  void AddInt(const std::string& name, std::int64_t* out, const std::string& help);
  void AddBool(const std::string& name, bool* out, const std::string& help);
  /// Positional arguments; `min`..`max` of them are accepted.
  void AddPositional(const std::string& name, std::vector<std::string>* out,
                     const std::string& help, int min, int max);

  /// Parses argv[1..] (argv[0] is the subcommand name). Returns -1 to go on, 0 after printing
  /// --help, 2 after printing a usage error to stderr.
  int Parse(int argc, char** argv);

  std::string Help() const;

 private:
  struct Option {
    std::string name;
    std::string help;
    std::string kind;  // "string", "number", "integer", "flag"
    bool required = false;
    bool seen = false;
    std::string default_text;
    std::function<bool(const std::string&)> set;  // false when the value does not parse
  };
  std::string usage_;
  std::string description_;
  std::vector<Option> options_;
  std::string positional_name_;
  std::string positional_help_;
  std::vector<std::string>* positional_ = nullptr;
  int positional_min_ = 0;
  int positional_max_ = 0;
};

}  // namespace inkcell::cli
