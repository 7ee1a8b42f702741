#include "common/command_line.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iostream>

#include "absl/flags/reflection.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/str_split.h"
#include "common/file_util.h"
#include "nlohmann/json.hpp"

namespace inkcell {
namespace {

std::string Dashed(absl::string_view name) { return absl::StrReplaceAll(name, {{"_", "-"}}); }

bool IsUnsigned(const absl::CommandLineFlag& f) {
  return f.IsOfType<std::uint64_t>() || f.IsOfType<std::uint32_t>() || f.IsOfType<std::uint16_t>();
}
bool IsInteger(const absl::CommandLineFlag& f) {
  return IsUnsigned(f) || f.IsOfType<int>() || f.IsOfType<std::int64_t>() ||
         f.IsOfType<std::int16_t>();
}
bool IsReal(const absl::CommandLineFlag& f) { return f.IsOfType<double>() || f.IsOfType<float>(); }

// What a value must be, for errors ("is not a valid ...") and --help ("--name=...").
std::string Kind(const absl::CommandLineFlag& f) {
  if (f.IsOfType<bool>()) return "true or false";
  if (IsUnsigned(f)) return "integer >= 0";
  if (IsInteger(f)) return "integer";
  if (IsReal(f)) return "number";
  return "value";
}
std::string Placeholder(const absl::CommandLineFlag& f) {
  if (f.IsOfType<bool>()) return "";
  if (IsInteger(f)) return " INT";
  if (IsReal(f)) return " NUMBER";
  if (f.IsOfType<std::vector<std::string>>()) return " A,B,... (repeatable)";
  return " STRING";
}

bool IsFinite(const absl::CommandLineFlag& f) {
  if (f.IsOfType<double>()) return std::isfinite(*f.TryGet<double>());
  if (f.IsOfType<float>()) return std::isfinite(*f.TryGet<float>());
  return true;
}

}  // namespace

std::string WrapText(absl::string_view text, std::size_t width, absl::string_view indent) {
  std::string out, line;
  for (absl::string_view word : absl::StrSplit(text, ' ', absl::SkipEmpty())) {
    if (!line.empty() && line.size() + 1 + word.size() > width) {
      absl::StrAppend(&out, indent, line, "\n");
      line.clear();
    }
    absl::StrAppend(&line, line.empty() ? "" : " ", word);
  }
  if (!line.empty()) absl::StrAppend(&out, indent, line, "\n");
  return out;
}

CommandLine::CommandLine(std::string program, std::string usage)
    : program_(std::move(program)), usage_(std::move(usage)) {}

CommandLine& CommandLine::TakeFlagsDefinedIn(absl::string_view file) {
  // CommandLineFlag::Filename() has the leading slashes removed (Abseil's default
  // normalize_filename).
  file.remove_prefix(std::min(file.size(), file.find_first_not_of("/\\")));
  std::vector<absl::string_view> names;
  for (const auto& [name, flag] : absl::GetAllFlags()) {
    if (flag->Filename() == file && !flag->IsRetired()) names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  for (absl::string_view name : names) TakeNamed(name);
  return *this;
}

CommandLine& CommandLine::TakeNamed(absl::string_view name, std::string help) {
  absl::CommandLineFlag* flag = absl::FindCommandLineFlag(name);
  if (flag == nullptr) {
    // A programming error (the flag is not linked in): say so at once rather than "unknown".
    std::cerr << program_ << ": no flag '" << name << "' is defined\n";
    std::abort();
  }
  for (Taken& t : flags_) {
    if (t.flag == flag) {
      if (!help.empty()) t.help = std::move(help);
      return *this;
    }
  }
  flags_.push_back({.flag = flag, .name = Dashed(name), .help = std::move(help)});
  return *this;
}

CommandLine& CommandLine::RequireNamed(absl::string_view name) {
  TakeNamed(name);
  for (Taken& t : flags_) {
    if (t.flag->Name() == name) t.required = true;
  }
  return *this;
}

CommandLine& CommandLine::TakePositional(std::string name, std::string help, int min, int max) {
  positional_name_ = std::move(name);
  positional_help_ = std::move(help);
  positional_min_ = min;
  positional_max_ = max;
  return *this;
}

CommandLine& CommandLine::TakeConfigFile() {
  config_ = true;
  return *this;
}

CommandLine::Taken* CommandLine::Find(absl::string_view written) {
  const std::string name = Dashed(written);
  for (Taken& t : flags_) {
    if (t.name == name) return &t;
  }
  return nullptr;
}

bool CommandLine::GivenNamed(absl::string_view name) const {
  for (const Taken& t : flags_) {
    if (t.flag->Name() == name) return t.given;
  }
  return false;
}

absl::Status CommandLine::Set(Taken& taken, absl::string_view value, absl::string_view where) {
  const std::string before = taken.flag->CurrentValue();
  // A list flag given again adds to the list (--fault a --fault b).
  const std::string text = taken.given && taken.flag->IsOfType<std::vector<std::string>>()
                               ? absl::StrCat(before, ",", value)
                               : std::string(value);
  std::string error;
  const bool parsed = taken.flag->ParseFrom(text, &error);
  if (!parsed || !IsFinite(*taken.flag)) {
    if (parsed) taken.flag->ParseFrom(before, &error);  // NaN or inf: keep the old value
    return absl::InvalidArgumentError(absl::StrCat(where, "--", taken.name, ": '", value,
                                                   "' is not a ", parsed ? "finite" : "valid", " ",
                                                   Kind(*taken.flag)));
  }
  taken.given = true;
  return absl::OkStatus();
}

absl::Status CommandLine::ApplyConfigFile(const std::string& path) {
  const std::string where = absl::StrCat("--config ", path, ": ");
  absl::StatusOr<std::string> text = ReadFileToString(path, std::size_t{1} << 20);
  if (!text.ok()) {
    // Missing or unreadable: the command line names a file it cannot have, so it is wrong.
    return absl::InvalidArgumentError(absl::StrCat(where, text.status().message()));
  }
  const nlohmann::json j = nlohmann::json::parse(*text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(where, "not a JSON object"));
  }
  for (const auto& [key, value] : j.items()) {
    Taken* t = Find(key);
    if (t == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat(where, "unknown key '", key, "'"));
    }
    std::string text_value;
    if (value.is_string()) {
      text_value = value.get<std::string>();
    } else if (value.is_boolean() || value.is_number()) {
      text_value = value.dump();
    } else {
      return absl::InvalidArgumentError(
          absl::StrCat(where, "'", key, "' must be a string, number or boolean"));
    }
    if (absl::Status s = Set(*t, text_value, where); !s.ok()) return s;
  }
  return absl::OkStatus();
}

absl::Status CommandLine::Parse(int argc, const char* const* argv) {
  for (Taken& t : flags_) {
    t.default_text = t.flag->CurrentValue();
    t.given = false;
  }
  parsed_ = true;
  help_ = false;
  positional_.clear();
  // --help first: it wins over everything else on the line.
  for (int i = 1; i < argc; ++i) {
    const absl::string_view a = argv[i];
    if (a == "--") break;
    if (a == "--help" || a == "-h") {
      help_ = true;
      return absl::OkStatus();
    }
  }
  // --config next, so the command line overrides the file.
  if (config_) {
    for (int i = 1; i < argc; ++i) {
      const absl::string_view a = argv[i];
      if (a == "--") break;
      if (a == "--config") {
        if (i + 1 >= argc) return absl::InvalidArgumentError("--config needs a value");
        if (absl::Status s = ApplyConfigFile(argv[++i]); !s.ok()) return s;
      } else if (absl::StartsWith(a, "--config=")) {
        if (absl::Status s = ApplyConfigFile(std::string(a.substr(9))); !s.ok()) return s;
      }
    }
  }
  bool flags_ended = false;
  for (int i = 1; i < argc; ++i) {
    const absl::string_view a = argv[i];
    if (!flags_ended && a == "--") {
      flags_ended = true;
      continue;
    }
    if (flags_ended || !absl::StartsWith(a, "--") || a.size() == 2) {
      if (static_cast<int>(positional_.size()) >= positional_max_) {
        return absl::InvalidArgumentError(absl::StrCat("unexpected argument '", a, "'"));
      }
      positional_.emplace_back(a);
      continue;
    }
    absl::string_view name = a.substr(2), value;
    const std::size_t eq = name.find('=');
    const bool has_value = eq != absl::string_view::npos;
    if (has_value) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    if (config_ && Dashed(name) == "config") {
      if (!has_value) ++i;  // applied above
      continue;
    }
    Taken* t = Find(name);
    if (t == nullptr) return absl::InvalidArgumentError(absl::StrCat("unknown flag --", name));
    if (!has_value) {
      if (t->flag->IsOfType<bool>()) {
        value = "true";
      } else if (i + 1 < argc) {
        value = argv[++i];
      } else {
        return absl::InvalidArgumentError(absl::StrCat("--", name, " needs a value"));
      }
    }
    if (absl::Status s = Set(*t, value, ""); !s.ok()) return s;
  }
  for (const Taken& t : flags_) {
    if (t.required && !t.given) {
      return absl::InvalidArgumentError(absl::StrCat("--", t.name, " is required"));
    }
  }
  if (static_cast<int>(positional_.size()) < positional_min_) {
    return absl::InvalidArgumentError(absl::StrCat("missing ", positional_name_));
  }
  return absl::OkStatus();
}

std::optional<int> CommandLine::ParseForMain(int argc, const char* const* argv) {
  if (absl::Status s = Parse(argc, argv); !s.ok()) {
    std::cerr << program_ << ": " << s.message() << " (see --help)\n";
    return 2;
  }
  if (help_) {
    std::cout << Help();
    return 0;
  }
  return std::nullopt;
}

std::string CommandLine::Help() const {
  constexpr std::size_t kWidth = 92;
  std::string out = usage_;
  if (!absl::EndsWith(out, "\n")) out += "\n";
  if (!positional_name_.empty()) {
    absl::StrAppend(&out, "\n", positional_name_, "\n", WrapText(positional_help_, kWidth, "    "));
  }
  absl::StrAppend(&out, "\nflags:\n");
  for (const Taken& t : flags_) {
    absl::StrAppend(&out, "  --", t.name, Placeholder(*t.flag), "\n");
    std::string help = t.help.empty() ? t.flag->Help() : t.help;
    const std::string def = parsed_ ? t.default_text : t.flag->CurrentValue();
    if (t.required) {
      absl::StrAppend(&help, " (required)");
    } else if (!def.empty() && !(t.flag->IsOfType<bool>() && def == "false")) {
      absl::StrAppend(&help, t.flag->IsOfType<std::string>()
                                 ? absl::StrCat(" (default: \"", def, "\")")
                                 : absl::StrCat(" (default: ", def, ")"));
    }
    absl::StrAppend(&out, WrapText(help, kWidth, "      "));
  }
  if (config_) {
    absl::StrAppend(&out, "  --config FILE\n",
                    WrapText("JSON object of flag values, keys as the flags above ({\"listen\": "
                             "\"127.0.0.1:7001\"}); the command line overrides it",
                             kWidth, "      "));
  }
  absl::StrAppend(&out, "  --help\n      this text\n");
  return out;
}

}  // namespace inkcell
