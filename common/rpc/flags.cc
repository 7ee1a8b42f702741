#include "common/rpc/flags.h"

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "nlohmann/json.hpp"

namespace inkcell::rpc {

FlagSet::FlagSet(std::string program, std::string description)
    : program_(std::move(program)), description_(std::move(description)) {}

void FlagSet::AddString(const std::string& name, std::string* out, const std::string& help) {
  flags_.push_back({name, help, "string", *out, [out](const std::string& v) {
                      *out = v;
                      return true;
                    }});
}

void FlagSet::AddInt(const std::string& name, int* out, const std::string& help) {
  flags_.push_back({name, help, "integer", std::to_string(*out),
                    [out](const std::string& v) { return absl::SimpleAtoi(v, out); }});
}

void FlagSet::AddUint64(const std::string& name, std::uint64_t* out, const std::string& help) {
  flags_.push_back({name, help, "integer", std::to_string(*out), [out](const std::string& v) {
                      return !v.empty() && v[0] != '-' && absl::SimpleAtoi(v, out);
                    }});
}

void FlagSet::AddDouble(const std::string& name, double* out, const std::string& help) {
  flags_.push_back({name, help, "number", absl::StrCat(*out),
                    [out](const std::string& v) { return absl::SimpleAtod(v, out); }});
}

void FlagSet::AddBool(const std::string& name, bool* out, const std::string& help) {
  flags_.push_back({name, help, "flag", *out ? "true" : "false",
                    [out](const std::string& v) { return absl::SimpleAtob(v, out); }});
}

FlagSet::Flag* FlagSet::Find(absl::string_view name) {
  for (Flag& f : flags_) {
    if (f.name == name) return &f;
  }
  return nullptr;
}

absl::Status FlagSet::Set(Flag& flag, const std::string& value, absl::string_view where) {
  if (!flag.set(value)) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, "--", flag.name, ": '", value, "' is not a valid ", flag.kind));
  }
  return absl::OkStatus();
}

absl::Status FlagSet::ApplyConfigFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileToString(path, std::size_t{1} << 20);
  if (!text.ok()) return text.status();
  const nlohmann::json j = nlohmann::json::parse(*text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat("--config ", path, ": not a JSON object"));
  }
  const std::string where = absl::StrCat("--config ", path, ": ");
  for (const auto& [key, value] : j.items()) {
    Flag* f = Find(key);
    if (f == nullptr || key == "config") {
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
    if (absl::Status s = Set(*f, text_value, where); !s.ok()) return s;
  }
  return absl::OkStatus();
}

absl::Status FlagSet::Parse(int argc, const char* const* argv) {
  // --config first, so the command line overrides the file.
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--config" && i + 1 < argc) {
      if (absl::Status s = ApplyConfigFile(argv[i + 1]); !s.ok()) return s;
    } else if (absl::StartsWith(a, "--config=")) {
      if (absl::Status s = ApplyConfigFile(a.substr(9)); !s.ok()) return s;
    }
  }
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      help_ = true;
      continue;
    }
    if (!absl::StartsWith(a, "--")) {
      return absl::InvalidArgumentError(absl::StrCat("unexpected argument '", a, "'"));
    }
    a = a.substr(2);
    std::string value;
    bool has_value = false;
    if (const std::size_t eq = a.find('='); eq != std::string::npos) {
      value = a.substr(eq + 1);
      a = a.substr(0, eq);
      has_value = true;
    }
    if (a == "config") {
      if (!has_value) ++i;  // applied above
      continue;
    }
    Flag* f = Find(a);
    if (f == nullptr) return absl::InvalidArgumentError(absl::StrCat("unknown flag --", a));
    if (!has_value) {
      if (f->kind == "flag") {
        value = "true";
      } else if (i + 1 < argc) {
        value = argv[++i];
      } else {
        return absl::InvalidArgumentError(absl::StrCat("--", a, " needs a value"));
      }
    }
    if (absl::Status s = Set(*f, value, ""); !s.ok()) return s;
  }
  return absl::OkStatus();
}

std::string FlagSet::Help() const {
  std::string out = absl::StrCat("usage: ", program_, " [flags]\n", description_, "\n\nflags:\n");
  for (const Flag& f : flags_) {
    absl::StrAppend(&out, "  --", f.name, f.kind == "flag" ? "" : absl::StrCat(" ", f.kind), "\n",
                    "      ", f.help);
    if (!f.default_text.empty()) absl::StrAppend(&out, " (default: ", f.default_text, ")");
    absl::StrAppend(&out, "\n");
  }
  absl::StrAppend(&out,
                  "  --config FILE\n      JSON object of flag values; the command line "
                  "overrides it\n  --help\n      this text\n");
  return out;
}

}  // namespace inkcell::rpc
