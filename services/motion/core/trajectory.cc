#include "services/motion/core/trajectory.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <system_error>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "common/file_util.h"
#include "common/status_macros.h"

namespace inkcell::motion {
namespace {

constexpr absl::string_view kHeader = "t,q1,q2,q3,q4,q5,q6,q7,valve";
constexpr int kColumns = 9;
constexpr const char* kColumnNames[kColumns] = {"t",  "q1", "q2", "q3",   "q4",
                                                "q5", "q6", "q7", "valve"};

constexpr int kTimeDecimals = 6;   // 1 µs
constexpr int kAngleDecimals = 9;  // 1 nrad
// Tolerance on t[0] = 0 and on every step against the first one, s.
constexpr double kTimeTolerance = 1e-6;
// Slack for the binary representation of decimal times, s.
constexpr double kTimeSlack = 1e-9;
// How far a sample time may be from k · cycle_s for the writer, s.
constexpr double kWriterTimeTolerance = 1e-9;
// The writer's bound on |value| (s or rad), so that every row fits in kMaxLineBytes.
constexpr double kMaxAbsValue = 1e6;
// The reader refuses longer lines (a written row is at most ~170 bytes).
constexpr std::size_t kMaxLineBytes = 256;

// `text` quoted for a message, cut to a readable length.
std::string Quote(absl::string_view text) {
  constexpr std::size_t kMax = 40;
  if (text.size() <= kMax) return absl::StrCat("'", text, "'");
  return absl::StrCat("'", text.substr(0, kMax), "...'");
}

absl::string_view Trim(absl::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

constexpr std::uint64_t kPow10[] = {1,      10,      100,      1000,      10000,
                                    100000, 1000000, 10000000, 100000000, 1000000000};

// Appends `value` in fixed notation with `decimals` (≤ 9) digits, as std::to_chars(fixed,
// decimals) would (correctly rounded, ties to even) but several times faster: the value is scaled
// to an integer count of the last digit, rounded using the exact product (an FMA gives the
// product's rounding error), and printed with integer std::to_chars. Values that round to zero are
// written as 0 (never "-0.000000"). Magnitudes whose scaled value does not fit 2^52 fall back to
// std::to_chars.
char* AppendFixed(char* p, char* end, double value, int decimals) {
  const std::uint64_t unit = kPow10[decimals];
  const double scale = static_cast<double>(unit);
  const double prod = value * scale;
  if (!(std::abs(prod) < 0x1p52)) {
    return std::to_chars(p, end, value, std::chars_format::fixed, decimals).ptr;
  }
  // value · scale = prod + err exactly. nearbyint rounds prod to nearest, ties to even; only
  // when prod is exactly halfway can err (|err| ≤ half an ulp of prod) change the result.
  const double err = std::fma(value, scale, -prod);
  double r = std::nearbyint(prod);
  const double d = prod - r;  // exact
  if (d == 0.5 && err > 0) r += 1;
  if (d == -0.5 && err < 0) r -= 1;
  if (r < 0) *p++ = '-';
  const auto n = static_cast<std::uint64_t>(std::abs(r));
  p = std::to_chars(p, end, n / unit).ptr;
  *p++ = '.';
  std::uint64_t rest = n % unit;
  for (int i = decimals - 1; i >= 0; --i) {
    p[i] = static_cast<char>('0' + rest % 10);
    rest /= 10;
  }
  return p + decimals;
}

absl::Status CheckWritable(const Trajectory& traj) {
  if (traj.samples.empty()) {
    return absl::InvalidArgumentError("trajectory: no samples to write");
  }
  if (!std::isfinite(traj.cycle_s) || traj.cycle_s < 1e-6 || traj.cycle_s > kMaxAbsValue) {
    return absl::InvalidArgumentError(
        absl::StrCat("trajectory.cycle_s: must be in [1e-6, 1e6] s, got ", traj.cycle_s));
  }
  const double t_end = static_cast<double>(traj.samples.size() - 1) * traj.cycle_s;
  if (t_end > kMaxAbsValue) {
    return absl::InvalidArgumentError(
        absl::StrCat("trajectory: duration ", t_end, " s is above the limit of 1e6 s"));
  }
  for (std::size_t k = 0; k < traj.samples.size(); ++k) {
    const TrajectorySample& s = traj.samples[k];
    const double expected = static_cast<double>(k) * traj.cycle_s;
    if (!std::isfinite(s.t) || std::abs(s.t - expected) > kWriterTimeTolerance) {
      return absl::InvalidArgumentError(absl::StrCat("trajectory.samples[", k,
                                                     "].t: must be k * cycle_s = ", expected,
                                                     " s (within 1 ns), got ", s.t));
    }
    for (int j = 0; j < 7; ++j) {
      if (!std::isfinite(s.q[j]) || std::abs(s.q[j]) > kMaxAbsValue) {
        return absl::InvalidArgumentError(absl::StrCat("trajectory.samples[", k, "].q[", j,
                                                       "]: must be finite and within 1e6 rad, got ",
                                                       s.q[j]));
      }
    }
  }
  return absl::OkStatus();
}

// Splits `line` at commas into `fields`; returns the number of fields (may exceed kColumns, in
// which case only the first kColumns are stored).
int SplitFields(absl::string_view line, absl::string_view (&fields)[kColumns]) {
  int n = 0;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    const absl::string_view field = line.substr(
        start, comma == absl::string_view::npos ? absl::string_view::npos : comma - start);
    if (n < kColumns) fields[n] = field;
    ++n;
    if (comma == absl::string_view::npos) return n;
    start = comma + 1;
  }
}

bool ParseFinite(absl::string_view field, double* out) {
  if (field.empty()) return false;
  const char* end = field.data() + field.size();
  const auto [ptr, ec] = std::from_chars(field.data(), end, *out);
  return ec == std::errc() && ptr == end && std::isfinite(*out);
}

}  // namespace

absl::Status WriteTrajectoryCsv(const std::string& path, const Trajectory& traj) {
  if (path.empty()) return absl::InvalidArgumentError("trajectory csv: empty path");
  INKCELL_RETURN_IF_ERROR(CheckWritable(traj));
  std::string out;
  // A row is at most ~170 bytes (CheckWritable bounds the values); typical rows are ~110.
  out.reserve(kHeader.size() + 1 + traj.samples.size() * 112);
  out.append(kHeader.data(), kHeader.size());
  out.push_back('\n');
  char row[kMaxLineBytes];
  char* const row_end = row + sizeof(row);
  for (std::size_t k = 0; k < traj.samples.size(); ++k) {
    const TrajectorySample& s = traj.samples[k];
    // t is written as k · cycle_s (s.t agrees within 1 ns), so the file's step is constant to
    // its printed precision whatever the rounding of s.t.
    char* p = AppendFixed(row, row_end, static_cast<double>(k) * traj.cycle_s, kTimeDecimals);
    for (int j = 0; j < 7; ++j) {
      *p++ = ',';
      p = AppendFixed(p, row_end, s.q[j], kAngleDecimals);
    }
    *p++ = ',';
    *p++ = s.valve ? '1' : '0';
    *p++ = '\n';
    out.append(row, static_cast<std::size_t>(p - row));
  }
  return WriteFileAtomic(path, out);
}

absl::StatusOr<Trajectory> ReadTrajectoryCsv(const std::string& path,
                                             const TrajectoryReadOptions& options) {
  // Header, then at most max_rows lines of at most kMaxLineBytes (+ '\r\n'); capped at 4 GiB.
  constexpr std::size_t kCap = std::size_t{4} << 30;
  const std::size_t per_row = kMaxLineBytes + 2;
  const std::size_t max_bytes = options.max_rows >= (kCap - kMaxLineBytes) / per_row
                                    ? kCap
                                    : kMaxLineBytes + 2 + options.max_rows * per_row;
  INKCELL_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path, max_bytes));
  return ParseTrajectoryCsv(text, options, path);
}

absl::StatusOr<Trajectory> ParseTrajectoryCsv(absl::string_view text,
                                              const TrajectoryReadOptions& options,
                                              absl::string_view name_hint) {
  const auto error = [&](std::size_t line, auto&&... parts) {
    return absl::InvalidArgumentError(absl::StrCat(name_hint, ":", line, ": ", parts...));
  };
  const auto column_error = [&](std::size_t line, int column, auto&&... parts) {
    return error(line, "column ", column + 1, " (", kColumnNames[column], "): ", parts...);
  };

  // Lines are cut at '\n'; a trailing '\r' is dropped (CRLF files). Blank lines at the very end
  // are ignored; anywhere else they are an error.
  std::size_t pos = 0;
  std::size_t line_no = 0;
  const auto next_line = [&](absl::string_view* line) {
    if (pos >= text.size()) return false;
    const char* begin = text.data() + pos;
    const void* nl = std::memchr(begin, '\n', text.size() - pos);
    const std::size_t len = nl == nullptr
                                ? text.size() - pos
                                : static_cast<std::size_t>(static_cast<const char*>(nl) - begin);
    *line = absl::string_view(begin, len);
    pos += len + 1;
    ++line_no;
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    return true;
  };

  absl::string_view line;
  if (!next_line(&line)) {
    return error(1, "empty file; expected the header '", kHeader, "'");
  }
  if (line.size() >= 3 && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);  // BOM
  if (line != kHeader) {
    return error(1, "header must be exactly '", kHeader, "', got ", Quote(line));
  }

  // Reserve the rows the text has (its lines left, one pass of memchr-speed counting), at most
  // the row limit: an estimate from the byte count (a row is ≥ 18 bytes) over-reserved a ball's
  // typical ~110-byte rows about six times.
  Trajectory traj;
  const std::size_t lines_left =
      pos >= text.size() ? 0
                         : static_cast<std::size_t>(std::count(
                               text.begin() + static_cast<std::ptrdiff_t>(pos), text.end(), '\n')) +
                               1;
  traj.samples.reserve(std::min(options.max_rows, lines_left));
  double first_step = 0;
  std::size_t first_step_line = 0;
  std::size_t blank_line = 0;  // first blank line not yet followed by data, 0 if none
  while (next_line(&line)) {
    if (Trim(line).empty()) {
      if (blank_line == 0) blank_line = line_no;
      continue;
    }
    if (blank_line != 0) return error(blank_line, "empty line before more data rows");
    if (traj.samples.size() >= options.max_rows) {
      return error(line_no, "more than max_rows = ", options.max_rows, " data rows");
    }
    if (line.size() > kMaxLineBytes) {
      return error(line_no, "line is ", line.size(), " bytes long, above the limit of ",
                   kMaxLineBytes);
    }
    absl::string_view fields[kColumns];
    const int n = SplitFields(line, fields);
    if (n != kColumns) {
      return error(line_no, "expected ", kColumns, " columns (", kHeader, "), got ", n);
    }
    TrajectorySample s;
    for (absl::string_view& f : fields) f = Trim(f);
    double values[kColumns - 1];
    for (int c = 0; c < kColumns - 1; ++c) {
      if (!ParseFinite(fields[c], &values[c])) {
        return column_error(line_no, c, "not a finite number: ", Quote(fields[c]));
      }
    }
    const absl::string_view valve = fields[kColumns - 1];
    if (valve != "0" && valve != "1") {
      return column_error(line_no, kColumns - 1, "must be 0 or 1, got ", Quote(valve));
    }
    s.t = values[0];
    std::copy(values + 1, values + (kColumns - 1), s.q.begin());  // not past the end
    s.valve = valve == "1";

    const std::size_t k = traj.samples.size();
    if (k == 0) {
      if (std::abs(s.t) > kTimeTolerance + kTimeSlack) {
        return column_error(line_no, 0, "the first time must be 0, got ", Quote(fields[0]));
      }
    } else {
      const double step = s.t - traj.samples.back().t;
      if (k == 1) {
        if (step < kTimeTolerance - kTimeSlack) {
          return column_error(line_no, 0, "time must increase by at least 1 us, got ",
                              Quote(fields[0]), " after ", traj.samples.back().t);
        }
        first_step = step;
        first_step_line = line_no;
      } else if (std::abs(step - first_step) > kTimeTolerance + kTimeSlack) {
        return column_error(line_no, 0, "step ", step, " s from the previous row differs from ",
                            "the cycle ", first_step, " s (line ", first_step_line,
                            ") by more than 1 us; t = ", Quote(fields[0]));
      }
    }
    traj.samples.push_back(s);
  }
  if (traj.samples.empty()) {
    return error(1, "no data rows after the header");
  }
  if (traj.samples.size() >= 2) {
    traj.cycle_s = (traj.samples.back().t - traj.samples.front().t) /
                   static_cast<double>(traj.samples.size() - 1);
  }
  return traj;
}

}  // namespace inkcell::motion
