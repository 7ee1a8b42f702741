#include "sim/ecat/sim_options.h"

#include <cmath>
#include <numbers>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace inkcell::ecat_sim {

namespace {

const char* KindName(FaultKind k) {
  switch (k) {
    case FaultKind::kDriveFault:
      return "drive-fault";
    case FaultKind::kStall:
      return "stall";
    case FaultKind::kSafeOp:
      return "safeop";
    case FaultKind::kEstop:
      return "estop";
    case FaultKind::kDelay:
      return "delay";
    case FaultKind::kDrop:
      return "drop";
  }
  return "?";
}

absl::Status BadFault(absl::string_view text, absl::string_view why) {
  return absl::InvalidArgumentError(
      absl::StrCat("--fault '", text, "': ", why,
                   " (expected drive-fault:AXIS@N, stall:AXIS@N, safeop:SLAVE@N, estop@N or "
                   "delay:MS@N)"));
}

}  // namespace

std::string FaultSpec::ToString() const {
  if (kind == FaultKind::kEstop) return absl::StrCat("estop@", at_lrw);
  return absl::StrCat(KindName(kind), ":", target, "@", at_lrw);
}

absl::StatusOr<FaultSpec> ParseFaultSpec(absl::string_view text) {
  const std::vector<absl::string_view> at = absl::StrSplit(text, '@');
  if (at.size() != 2) return BadFault(text, "needs exactly one '@N'");
  FaultSpec f;
  if (!absl::SimpleAtoi(at[1], &f.at_lrw) || f.at_lrw < 0) {
    return BadFault(text, absl::StrCat("'", at[1], "' is not an LRW count >= 0"));
  }
  if (at[0] == "estop") {
    f.kind = FaultKind::kEstop;
    return f;
  }
  const std::vector<absl::string_view> kv = absl::StrSplit(at[0], ':');
  if (kv.size() != 2) return BadFault(text, "needs KIND:NUMBER before '@'");
  if (kv[0] == "drive-fault") {
    f.kind = FaultKind::kDriveFault;
  } else if (kv[0] == "stall") {
    f.kind = FaultKind::kStall;
  } else if (kv[0] == "safeop") {
    f.kind = FaultKind::kSafeOp;
  } else if (kv[0] == "delay") {
    f.kind = FaultKind::kDelay;
  } else if (kv[0] == "drop") {
    f.kind = FaultKind::kDrop;
  } else {
    return BadFault(text, absl::StrCat("unknown fault kind '", kv[0], "'"));
  }
  if (!absl::SimpleAtoi(kv[1], &f.target)) {
    return BadFault(text, absl::StrCat("'", kv[1], "' is not a number"));
  }
  return f;
}

absl::StatusOr<std::vector<double>> ParsePositionList(absl::string_view text) {
  std::vector<double> out;
  for (absl::string_view s : absl::StrSplit(text, ',')) {
    double v = 0.0;
    if (!absl::SimpleAtod(s, &v) || !std::isfinite(v)) {
      return absl::InvalidArgumentError(
          absl::StrCat("--initial-position: '", s, "' is not a finite number (in '", text, "')"));
    }
    out.push_back(v);
  }
  return out;
}

DeviceProfile SimOptions::ProfileAt(int position) const {
  if (position >= 0 && static_cast<std::size_t>(position) < profiles.size()) {
    return profiles[static_cast<std::size_t>(position)];
  }
  return position < drives ? DeviceProfile::kCspDrive : DeviceProfile::kValveIo;
}

absl::Status ParseProfileSpec(absl::string_view text, SimOptions& options) {
  const std::size_t eq = text.find('=');
  int position = 0;
  if (eq == absl::string_view::npos || !absl::SimpleAtoi(text.substr(0, eq), &position) ||
      position < 1 || position > options.drives + options.io) {
    return absl::InvalidArgumentError(absl::StrCat(
        "profile \"", text.substr(0, 64), "\": expected POSITION=PROFILE with POSITION in 1..",
        options.drives + options.io));
  }
  const absl::string_view value = text.substr(eq + 1);
  if (absl::StartsWith(value, "esi:")) {
    SimOptions::EsiSlave e;
    e.position = position - 1;
    absl::string_view path = value.substr(4);
    if (const std::size_t hash = path.rfind('#'); hash != absl::string_view::npos) {
      const absl::string_view which = path.substr(hash + 1);
      path = path.substr(0, hash);
      const std::size_t slash = which.find('/');
      auto number = [](absl::string_view t, std::uint32_t& out) {
        if (absl::ConsumePrefix(&t, "0x") || absl::ConsumePrefix(&t, "0X")) {
          return absl::SimpleHexAtoi(t, &out);
        }
        return absl::SimpleAtoi(t, &out);
      };
      if (slash == absl::string_view::npos || !number(which.substr(0, slash), e.product) ||
          !number(which.substr(slash + 1), e.revision)) {
        return absl::InvalidArgumentError(absl::StrCat("profile \"", text.substr(0, 128),
                                                       "\": expected esi:FILE#PRODUCT/REVISION"));
      }
    }
    if (path.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("profile \"", text.substr(0, 128), "\": esi: needs a file"));
    }
    e.path = std::string(path);
    options.esi_slaves.push_back(std::move(e));
    return absl::OkStatus();
  }
  absl::StatusOr<DeviceProfile> p = ParseDeviceProfile(value);
  if (!p.ok()) return p.status();
  for (int i = static_cast<int>(options.profiles.size()); i < options.drives + options.io; ++i) {
    options.profiles.push_back(options.ProfileAt(i));
  }
  options.profiles[static_cast<std::size_t>(position - 1)] = *p;
  return absl::OkStatus();
}

double SimOptions::CountsPerRad() const {
  return static_cast<double>(counts_per_rev) / (2.0 * std::numbers::pi);
}

absl::Status SimOptions::Validate() const {
  auto bad = [](absl::string_view field, auto value, absl::string_view why) {
    return absl::InvalidArgumentError(absl::StrCat(field, " = ", value, ": ", why));
  };
  if (drives < 0 || drives > 64) return bad("drives", drives, "must be in 0..64");
  if (io < 0 || io > 8) return bad("io", io, "must be in 0..8");
  if (drives + io == 0) return bad("drives + io", 0, "the chain needs at least one slave");
  if (!(drop_rate >= 0.0 && drop_rate < 1.0))
    return bad("drop_rate", drop_rate, "must be in [0, 1)");
  if (counts_per_rev < 2 || counts_per_rev > (std::int64_t{1} << 30)) {
    return bad("counts_per_rev", counts_per_rev, "must be in 2..2^30");
  }
  if (!initial_position_rad.empty() &&
      initial_position_rad.size() != static_cast<std::size_t>(drives)) {
    return bad("initial_position_rad", absl::StrCat(initial_position_rad.size(), " values"),
               absl::StrCat("needs one value per drive (", drives, ")"));
  }
  for (std::size_t i = 0; i < initial_position_rad.size(); ++i) {
    const double q = initial_position_rad[i];
    if (!std::isfinite(q) || std::abs(q * CountsPerRad()) > 2.0e9) {
      return bad(absl::StrCat("initial_position_rad[", i, "]"), q,
                 "must be finite and within the 32-bit position range");
    }
  }
  auto positive = [&](absl::string_view field, double v) -> absl::Status {
    if (!(std::isfinite(v) && v > 0.0)) return bad(field, v, "must be a positive finite number");
    return absl::OkStatus();
  };
  if (absl::Status s = positive("velocity_limit_rad_s", velocity_limit_rad_s); !s.ok()) return s;
  if (absl::Status s = positive("time_constant_s", time_constant_s); !s.ok()) return s;
  if (absl::Status s = positive("quick_stop_decel_rad_s2", quick_stop_decel_rad_s2); !s.ok()) {
    return s;
  }
  if (!(std::isfinite(noise_counts) && noise_counts >= 0.0)) {
    return bad("noise_counts", noise_counts, "must be finite and >= 0");
  }
  if (default_cycle_ns < 10000 || default_cycle_ns > 1000000000) {
    return bad("default_cycle_ns", default_cycle_ns, "must be in [10 µs, 1 s]");
  }
  if (!profiles.empty() && profiles.size() != static_cast<std::size_t>(drives + io)) {
    return bad("profiles", absl::StrCat(profiles.size(), " values"),
               absl::StrCat("needs one profile per slave (", drives + io, ")"));
  }
  for (std::size_t i = 0; i < profiles.size(); ++i) {
    const bool drive_position = static_cast<int>(i) < drives;
    if (IsDriveProfile(profiles[i]) != drive_position) {
      return bad(absl::StrCat("profiles[", i + 1, "]"), DeviceProfileName(profiles[i]),
                 drive_position ? "a drive position needs a drive profile"
                                : "an I/O position needs an I/O profile");
    }
  }
  std::vector<bool> esi_at(static_cast<std::size_t>(drives + io), false);
  for (const EsiSlave& e : esi_slaves) {
    if (e.position < 0 || e.position >= drives + io ||
        esi_at[static_cast<std::size_t>(e.position)]) {
      return bad("esi_slaves position", e.position + 1,
                 absl::StrCat("must be in 1..", drives + io, " and given once"));
    }
    esi_at[static_cast<std::size_t>(e.position)] = true;
    if (e.path.empty()) return bad("esi_slaves path", "\"\"", "needs a file");
  }
  if (!dc_drift_ppm.empty() && dc_drift_ppm.size() != static_cast<std::size_t>(drives + io)) {
    return bad("dc_drift_ppm", absl::StrCat(dc_drift_ppm.size(), " values"),
               absl::StrCat("needs one per slave (", drives + io, ")"));
  }
  for (double ppm : dc_drift_ppm) {
    if (!(std::isfinite(ppm) && std::abs(ppm) <= 1000.0)) {
      return bad("dc_drift_ppm", ppm, "must be within ±1000 ppm");
    }
  }
  if (dc_hop_delay_ns < 0 || dc_hop_delay_ns > 100000) {
    return bad("dc_hop_delay_ns", dc_hop_delay_ns, "must be in [0, 100 µs]");
  }
  for (const FaultSpec& f : faults) {
    const std::string name = absl::StrCat("fault ", f.ToString());
    if (f.at_lrw < 0) return bad(name, f.at_lrw, "the LRW count must be >= 0");
    switch (f.kind) {
      case FaultKind::kDriveFault:
      case FaultKind::kStall:
        if (f.target < 1 || f.target > drives) {
          return bad(name, f.target, absl::StrCat("the axis must be in 1..", drives));
        }
        break;
      case FaultKind::kSafeOp:
        if (f.target < 1 || f.target > drives + io) {
          return bad(name, f.target, absl::StrCat("the slave must be in 1..", drives + io));
        }
        break;
      case FaultKind::kEstop:
        if (io < 1) return bad(name, io, "an e-stop needs an I/O slave (io >= 1)");
        break;
      case FaultKind::kDelay:
        if (f.target < 1 || f.target > 10000) return bad(name, f.target, "must be 1..10000 ms");
        break;
      case FaultKind::kDrop:
        if (f.target < 1 || f.target > 100000) {
          return bad(name, f.target, "must be 1..100000 frames");
        }
        break;
    }
  }
  return absl::OkStatus();
}

}  // namespace inkcell::ecat_sim
