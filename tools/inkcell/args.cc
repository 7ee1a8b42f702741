#include "tools/inkcell/args.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <sstream>

namespace inkcell::cli {

Args::Args(std::string usage, std::string description)
    : usage_(std::move(usage)), description_(std::move(description)) {}

void Args::AddString(const std::string& name, std::string* out, const std::string& help,
                     bool required) {
  options_.push_back({name, help, "string", required, false, out->empty() ? "" : *out,
                      [out](const std::string& v) {
                        *out = v;
                        return true;
                      }});
}

void Args::AddDouble(const std::string& name, double* out, const std::string& help) {
  std::ostringstream def;
  def << *out;
  options_.push_back({name, help, "number", false, false, def.str(), [out](const std::string& v) {
                        char* end = nullptr;
                        const double d = std::strtod(v.c_str(), &end);
                        if (v.empty() || *end != '\0' || !std::isfinite(d)) return false;
                        *out = d;
                        return true;
                      }});
}

void Args::AddInt(const std::string& name, std::int64_t* out, const std::string& help) {
  options_.push_back(
      {name, help, "integer", false, false, std::to_string(*out), [out](const std::string& v) {
         std::int64_t x = 0;
         auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
         if (ec != std::errc() || p != v.data() + v.size()) return false;
         *out = x;
         return true;
       }});
}

void Args::AddBool(const std::string& name, bool* out, const std::string& help) {
  options_.push_back({name, help, "flag", false, false, "", [out](const std::string& v) {
                        if (v == "" || v == "true" || v == "1") {
                          *out = true;
                        } else if (v == "false" || v == "0") {
                          *out = false;
                        } else {
                          return false;
                        }
                        return true;
                      }});
}

void Args::AddPositional(const std::string& name, std::vector<std::string>* out,
                         const std::string& help, int min, int max) {
  positional_name_ = name;
  positional_help_ = help;
  positional_ = out;
  positional_min_ = min;
  positional_max_ = max;
}

std::string Args::Help() const {
  std::ostringstream o;
  o << "usage: " << usage_ << "\n\n" << description_ << "\n";
  if (positional_ != nullptr)
    o << "\n  " << positional_name_ << "\n      " << positional_help_ << "\n";
  o << "\noptions:\n";
  for (const Option& opt : options_) {
    o << "  --" << opt.name;
    if (opt.kind != "flag") o << " <" << opt.kind << ">";
    o << "\n      " << opt.help;
    if (opt.required) o << " (required)";
    if (!opt.default_text.empty() && opt.kind != "flag")
      o << " [default: " << opt.default_text << "]";
    o << "\n";
  }
  o << "  --help\n      print this help\n";
  return o.str();
}

int Args::Parse(int argc, char** argv) {
  int positional_count = 0;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout << Help();
      return 0;
    }
    if (a.rfind("--", 0) == 0 && a.size() > 2) {
      std::string name = a.substr(2);
      std::string value;
      bool has_value = false;
      if (auto eq = name.find('='); eq != std::string::npos) {
        value = name.substr(eq + 1);
        name = name.substr(0, eq);
        has_value = true;
      }
      Option* opt = nullptr;
      for (Option& o : options_) {
        if (o.name == name) opt = &o;
      }
      if (opt == nullptr) {
        std::cerr << "error: unknown option --" << name << " (see --help)\n";
        return 2;
      }
      if (!has_value && opt->kind != "flag") {
        if (i + 1 >= argc) {
          std::cerr << "error: option --" << name << " needs a value\n";
          return 2;
        }
        value = argv[++i];
      }
      if (!opt->set(value)) {
        std::cerr << "error: option --" << name << ": '" << value << "' is not a valid "
                  << opt->kind << "\n";
        return 2;
      }
      opt->seen = true;
      continue;
    }
    if (positional_ == nullptr || positional_count >= positional_max_) {
      std::cerr << "error: unexpected argument '" << a << "' (see --help)\n";
      return 2;
    }
    positional_->push_back(a);
    ++positional_count;
  }
  for (const Option& o : options_) {
    if (o.required && !o.seen) {
      std::cerr << "error: --" << o.name << " is required (see --help)\n";
      return 2;
    }
  }
  if (positional_ != nullptr && positional_count < positional_min_) {
    std::cerr << "error: missing " << positional_name_ << " (see --help)\n";
    return 2;
  }
  return -1;
}

}  // namespace inkcell::cli
