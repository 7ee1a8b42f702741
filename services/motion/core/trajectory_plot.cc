// WriteTrajectoryPlot / EncodeTrajectoryPlot: joint positions and velocities of a trajectory over
// time, with the limits, the valve-on spans and every limit violation marked (see
// trajectory_plot.h).
#include "services/motion/core/trajectory_plot.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "common/file_util.h"
#include "common/raster.h"
#include "common/status_macros.h"

namespace inkcell::motion {
namespace {

constexpr int kTurntable = kTurntableAxis;

// Layout, pixels.
constexpr int kWidth = kTrajectoryPlotWidth;
constexpr int kHeight = kTrajectoryPlotHeight;
constexpr int kLeft = 110;  // y tick labels
constexpr int kRight = 30;
constexpr int kPanelsTop = 160;  // title, summary, legend above
constexpr int kBottom = 64;      // x tick labels and caption
constexpr int kPanelGap = 44;    // the next panel's title sits in the gap
constexpr int kTextScale = 2;

// Colours: white background, one distinct colour per axis (none of them red: red is reserved for
// limit violations).
constexpr Rgb kBackground{255, 255, 255};
constexpr Rgb kText{30, 30, 30};
constexpr Rgb kDimText{100, 100, 100};
constexpr Rgb kFrame{90, 90, 90};
constexpr Rgb kGrid{228, 228, 228};
constexpr Rgb kZero{170, 170, 170};
constexpr Rgb kValve{255, 200, 60};
constexpr double kValveAlpha = 0.28;
constexpr Rgb kViolation{220, 0, 0};
constexpr Rgb kClearanceMark{130, 40, 200};
constexpr std::array<Rgb, kAxes> kAxisColor = {{
    {31, 119, 180},   // q1 blue
    {255, 127, 14},   // q2 orange
    {44, 160, 44},    // q3 green
    {148, 103, 189},  // q4 purple
    {140, 86, 75},    // q5 brown
    {23, 190, 207},   // q6 cyan
    {40, 40, 40},     // q7 turntable, near black
}};

// Velocity panel range: at most this factor times the largest velocity limit.
constexpr double kVelocityClip = 2.5;

// The turntable gets its own panel when including it would stretch the robot joints' position
// range by more than this factor.
constexpr double kOwnPanelFactor = 2.0;

std::string Fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  std::string s = buf;
  if (s.find_first_not_of("-0.") == std::string::npos && s[0] == '-') s.erase(0, 1);  // "-0.0"
  return s;
}

// A "nice" tick step (1, 2 or 5 × 10^k) giving about `target` intervals over `range`.
double NiceStep(double range, int target) {
  if (!(range > 0)) return 1.0;
  const double raw = range / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  return (f < 1.5 ? 1.0 : f < 3.5 ? 2.0 : f < 7.5 ? 5.0 : 10.0) * mag;
}

int StepDecimals(double step) {
  return std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
}

// A plot panel: the data rectangle [x0, x0 + w) × [y0, y0 + h) showing times [0, t_end] and
// values [lo, hi].
struct Panel {
  int x0 = 0, y0 = 0, w = 0, h = 0;
  double t_end = 1, lo = 0, hi = 1;

  double X(double t) const { return x0 + t / t_end * (w - 1); }
  /// Values outside [lo, hi] are drawn on the panel's edge.
  double Y(double v) const { return y0 + (hi - std::clamp(v, lo, hi)) / (hi - lo) * (h - 1); }
  bool Contains(double v) const { return v >= lo && v <= hi; }
};

// [lo, hi] padded by 6 % (and widened to at least `min_span`), for a panel's value range.
void PadRange(double& lo, double& hi, double min_span) {
  if (hi - lo < min_span) {
    const double mid = 0.5 * (lo + hi);
    lo = mid - 0.5 * min_span;
    hi = mid + 0.5 * min_span;
  }
  const double pad = 0.06 * (hi - lo);
  lo -= pad;
  hi += pad;
}

// Calls fn(x, lo, hi, first, last) once per pixel column with samples, in order: the min/max of
// the values whose times fall into the column and its first and last value. Keeps every spike
// visible however many samples share a column.
template <typename TimeFn, typename ValueFn, typename Fn>
void ForEachColumn(const Panel& p, std::size_t n, TimeFn&& time, ValueFn&& value, Fn&& fn) {
  int col = -1;
  double lo = 0, hi = 0, first = 0, last = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const int c = static_cast<int>(std::lround(p.X(time(k))));
    const double v = value(k);
    if (c != col) {
      if (col >= 0) fn(col, lo, hi, first, last);
      col = c;
      lo = hi = first = v;
    }
    lo = std::min(lo, v);
    hi = std::max(hi, v);
    last = v;
  }
  if (col >= 0) fn(col, lo, hi, first, last);
}

// A series as a line: through every sample when there are fewer samples than columns, otherwise
// as a min/max envelope per pixel column joined column to column.
template <typename TimeFn, typename ValueFn>
void DrawSeries(Image& image, const Panel& p, std::size_t n, TimeFn&& time, ValueFn&& value,
                Rgb color) {
  constexpr double kThickness = 1.8;
  if (n == 1) {
    FillCircle(image, p.X(time(0)), p.Y(value(0)), 2.5, color);
    return;
  }
  if (n <= static_cast<std::size_t>(p.w)) {
    for (std::size_t k = 1; k < n; ++k) {
      DrawLine(image, p.X(time(k - 1)), p.Y(value(k - 1)), p.X(time(k)), p.Y(value(k)), color,
               kThickness);
    }
    return;
  }
  bool have_prev = false;
  double prev_x = 0, prev_last = 0;
  ForEachColumn(p, n, time, value, [&](int x, double lo, double hi, double first, double last) {
    if (have_prev) DrawLine(image, prev_x, p.Y(prev_last), x, p.Y(first), color, kThickness);
    DrawLine(image, x, p.Y(lo), x, p.Y(hi), color, kThickness);
    have_prev = true;
    prev_x = x;
    prev_last = last;
  });
}

// Names of a set of axes, consecutive runs collapsed: {0,1,2,3,4,5} → "q1-q6", {0,2} → "q1 q3".
std::string AxisNames(const std::vector<int>& axes) {
  std::string out;
  for (std::size_t i = 0; i < axes.size();) {
    std::size_t j = i;
    while (j + 1 < axes.size() && axes[j + 1] == axes[j] + 1) ++j;
    absl::StrAppend(&out, out.empty() ? "" : " ", "q", axes[i] + 1);
    if (j > i) absl::StrAppend(&out, j == i + 1 ? " q" : "-q", axes[j] + 1);
    i = j + 1;
  }
  return out;
}

// Groups of axes (among `axes`) sharing the same limit value, in order of first appearance.
std::vector<std::pair<double, std::vector<int>>> GroupByLimit(
    const std::array<double, kAxes>& values, const std::vector<int>& axes) {
  std::vector<std::pair<double, std::vector<int>>> groups;
  for (int j : axes) {
    auto it = std::find_if(groups.begin(), groups.end(), [&](const auto& g) {
      return std::abs(g.first - values[j]) <= 1e-9 * std::max(1.0, std::abs(values[j]));
    });
    if (it == groups.end()) {
      groups.push_back({values[j], {j}});
    } else {
      it->second.push_back(j);
    }
  }
  return groups;
}

// Horizontal dashed lines for the limits `values` of `axes` (those within the panel's range), in
// the axis colours; axes sharing a value share one line whose dashes cycle through their colours.
void DrawLimits(Image& image, const Panel& p, const std::array<double, kAxes>& values,
                const std::vector<int>& axes, double sign = 1.0) {
  constexpr double kDash = 9.0, kSlot = 14.0;
  for (const auto& [value, group] : GroupByLimit(values, axes)) {
    const double v = sign * value;
    if (!std::isfinite(v) || v < p.lo || v > p.hi) continue;
    const double period = kSlot * static_cast<double>(group.size());
    for (std::size_t i = 0; i < group.size(); ++i) {
      DrawDashedLine(image, p.x0, p.Y(v), p.x0 + p.w - 1, p.Y(v), kAxisColor[group[i]], 2.0, kDash,
                     period - kDash, std::fmod(period - kSlot * static_cast<double>(i), period));
    }
  }
}

// A red tick on the strip along the panel's bottom edge at pixel column x.
void MarkStrip(Image& image, const Panel& p, int x) {
  FillRect(image, x - 2, p.y0 + p.h - 9, 5, 9, kViolation);
}

// Marks the samples whose value fails `ok`: a red dot per pixel column (at the worst value in
// it) and a red tick on a strip along the panel's bottom edge, so even one sample is seen.
template <typename TimeFn, typename ValueFn, typename OkFn>
void MarkViolations(Image& image, const Panel& p, std::size_t n, TimeFn&& time, ValueFn&& value,
                    OkFn&& ok) {
  int col = -1;
  double worst = 0, worst_excess = -1;
  const auto flush = [&] {
    if (col < 0) return;
    FillRect(image, col - 1, p.y0, 3, p.h, kViolation, 0.15);
    FillCircle(image, col, p.Y(worst), 6.0, kBackground);
    FillCircle(image, col, p.Y(worst), 4.5, kViolation);
    MarkStrip(image, p, col);
  };
  for (std::size_t k = 0; k < n; ++k) {
    const double v = value(k);
    const double excess = ok(v);  // ≤ 0 within the limit
    if (excess <= 0) continue;
    const int c = static_cast<int>(std::lround(p.X(time(k))));
    if (c != col) {
      flush();
      col = c;
      worst_excess = -1;
    }
    if (excess > worst_excess) {
      worst_excess = excess;
      worst = v;
    }
  }
  flush();
}

// Valve-on spans [start, end) in seconds; a span runs to the time of the first sample after it
// (one cycle past its last on sample at the end).
std::vector<std::pair<double, double>> ValveSpans(const Trajectory& traj, double cycle) {
  std::vector<std::pair<double, double>> spans;
  const auto& s = traj.samples;
  for (std::size_t k = 0; k < s.size(); ++k) {
    if (!s[k].valve) continue;
    const double start = s[k].t;
    while (k + 1 < s.size() && s[k + 1].valve) ++k;
    spans.emplace_back(start, k + 1 < s.size() ? s[k + 1].t : s[k].t + cycle);
  }
  return spans;
}

// Background of a panel: valve shading, grid, zero line, frame and ticks with labels.
void DrawPanelBase(Image& image, const Panel& p, absl::string_view title,
                   const std::vector<std::pair<double, double>>& valve_spans, bool time_labels) {
  for (const auto& [a, b] : valve_spans) {
    const int xa = static_cast<int>(std::floor(p.X(a)));
    const int xb = std::min(static_cast<int>(std::ceil(p.X(std::min(b, p.t_end)))), p.x0 + p.w);
    FillRect(image, xa, p.y0, std::max(1, xb - xa), p.h, kValve, kValveAlpha);
  }
  // Time ticks.
  const double t_step = NiceStep(p.t_end, 10);
  const int t_dec = StepDecimals(t_step);
  for (int i = 0;; ++i) {
    const double t = i * t_step;
    if (t > p.t_end * (1 + 1e-9)) break;
    const double x = p.X(t);
    DrawLine(image, x, p.y0, x, p.y0 + p.h - 1, kGrid, 1.0, false);
    DrawLine(image, x, p.y0 + p.h, x, p.y0 + p.h + 5, kFrame, 1.0, false);
    if (time_labels) {
      const std::string label = Fixed(t, t_dec);
      DrawText(image, static_cast<int>(x) - TextWidth(label, kTextScale) / 2, p.y0 + p.h + 10,
               label, kText, kTextScale);
    }
  }
  // Value ticks.
  const double v_step = NiceStep(p.hi - p.lo, std::max(2, p.h / 60));
  const int v_dec = StepDecimals(v_step);
  for (double v = std::ceil(p.lo / v_step) * v_step; v <= p.hi; v += v_step) {
    const double y = p.Y(std::abs(v) < 1e-9 * v_step ? 0.0 : v);
    DrawLine(image, p.x0, y, p.x0 + p.w - 1, y, kGrid, 1.0, false);
    DrawLine(image, p.x0 - 6, y, p.x0 - 1, y, kFrame, 1.0, false);
    const std::string label = Fixed(v, v_dec);
    DrawText(image, p.x0 - 10 - TextWidth(label, kTextScale), static_cast<int>(y) - 7, label, kText,
             kTextScale);
  }
  if (p.Contains(0.0)) DrawLine(image, p.x0, p.Y(0), p.x0 + p.w - 1, p.Y(0), kZero, 1.0, false);
  DrawText(image, p.x0, p.y0 - 24, title, kText, kTextScale);
}

void DrawPanelFrame(Image& image, const Panel& p) {
  const double l = p.x0 - 0.5, r = p.x0 + p.w - 0.5, t = p.y0 - 0.5, b = p.y0 + p.h - 0.5;
  DrawLine(image, l, t, r, t, kFrame, 1.0, false);
  DrawLine(image, l, b, r, b, kFrame, 1.0, false);
  DrawLine(image, l, t, l, b, kFrame, 1.0, false);
  DrawLine(image, r, t, r, b, kFrame, 1.0, false);
}

absl::Status CheckPlotInput(const Trajectory& traj, const AxisLimits& limits) {
  if (traj.samples.empty()) return absl::InvalidArgumentError("trajectory plot: no samples");
  const auto& s = traj.samples;
  for (std::size_t k = 0; k < s.size(); ++k) {
    if (!std::isfinite(s[k].t) || (k > 0 && !(s[k].t > s[k - 1].t))) {
      return absl::InvalidArgumentError(absl::StrCat(
          "trajectory.samples[", k, "].t: must be finite and increasing, got ", s[k].t));
    }
    for (int j = 0; j < kAxes; ++j) {
      if (!std::isfinite(s[k].q[j])) {
        return absl::InvalidArgumentError(
            absl::StrCat("trajectory.samples[", k, "].q[", j, "]: not finite: ", s[k].q[j]));
      }
    }
  }
  for (int j = 0; j < kAxes; ++j) {
    if (!std::isfinite(limits.vel[j]) || !(limits.vel[j] > 0)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "limits.vel[", j, "]: must be a positive finite rad/s, got ", limits.vel[j]));
    }
    if (std::isnan(limits.pos_min[j]) || std::isnan(limits.pos_max[j]) ||
        limits.pos_min[j] > limits.pos_max[j]) {
      return absl::InvalidArgumentError(absl::StrCat("limits.pos_min/pos_max[", j,
                                                     "]: need pos_min <= pos_max, got ",
                                                     limits.pos_min[j], " / ", limits.pos_max[j]));
    }
  }
  return absl::OkStatus();
}

// How far v is outside [lo, hi] (≤ 0 inside).
double Excess(double v, double lo, double hi) { return std::max(v - hi, lo - v); }

}  // namespace

absl::Status WriteTrajectoryPlot(const std::string& path, const Trajectory& traj,
                                 const AxisLimits& limits) {
  return WriteTrajectoryPlot(path, traj, limits, TrajectoryPlotMarks{});
}

absl::Status WriteTrajectoryPlot(const std::string& path, const Trajectory& traj,
                                 const AxisLimits& limits, const TrajectoryPlotMarks& marks) {
  if (path.empty()) return absl::InvalidArgumentError("PNG path: empty");
  INKCELL_ASSIGN_OR_RETURN(const std::string png, EncodeTrajectoryPlot(traj, limits, marks));
  return WriteFileAtomic(path, png);
}

absl::StatusOr<std::string> EncodeTrajectoryPlot(const Trajectory& traj, const AxisLimits& limits,
                                                 const TrajectoryPlotMarks& marks) {
  INKCELL_RETURN_IF_ERROR(CheckPlotInput(traj, limits));
  if (marks.min_clearance_sample && *marks.min_clearance_sample >= traj.samples.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("min_clearance_sample ", *marks.min_clearance_sample, " is not one of the ",
                     traj.samples.size(), " samples"));
  }
  const auto& s = traj.samples;
  const std::size_t n = s.size();
  const double cycle = n >= 2 ? (s.back().t - s.front().t) / static_cast<double>(n - 1)
                              : (traj.cycle_s > 0 ? traj.cycle_s : 0.001);
  const double t_end = std::max(s.back().t, cycle);

  // Ranges and statistics in one pass over the samples. Velocities are forward differences
  // placed at the middle of their interval.
  std::array<double, kAxes> q_lo, q_hi;
  q_lo.fill(std::numeric_limits<double>::infinity());
  q_hi.fill(-std::numeric_limits<double>::infinity());
  double v_lo = 0, v_hi = 0;
  std::array<std::size_t, kAxes> vel_over{}, pos_over{};
  double worst_ratio = 0, worst_t = 0;
  int worst_axis = 0;
  const auto vel = [&](std::size_t k, int j) {
    return (s[k + 1].q[j] - s[k].q[j]) / (s[k + 1].t - s[k].t);
  };
  const auto vel_time = [&](std::size_t k) { return 0.5 * (s[k].t + s[k + 1].t); };
  for (std::size_t k = 0; k < n; ++k) {
    for (int j = 0; j < kAxes; ++j) {
      const double q = s[k].q[j];
      q_lo[j] = std::min(q_lo[j], q);
      q_hi[j] = std::max(q_hi[j], q);
      if (Excess(q, limits.pos_min[j], limits.pos_max[j]) > 0) ++pos_over[j];
      if (k + 1 < n) {
        const double v = vel(k, j);
        v_lo = std::min(v_lo, v);
        v_hi = std::max(v_hi, v);
        const double ratio = std::abs(v) / limits.vel[j];
        if (ratio > 1) ++vel_over[j];
        if (ratio > worst_ratio) {
          worst_ratio = ratio;
          worst_axis = j;
          worst_t = vel_time(k);
        }
      }
    }
  }
  // Limits always in view; beyond kVelocityClip × the largest limit values are drawn on the
  // panel's edge (they are far over the limit and marked anyway), so one glitch sample cannot
  // flatten every other curve.
  double max_vel_limit = 0;
  for (int j = 0; j < kAxes; ++j) max_vel_limit = std::max(max_vel_limit, limits.vel[j]);
  const double vel_clip = kVelocityClip * max_vel_limit;
  const bool vel_clipped = v_lo < -vel_clip || v_hi > vel_clip;
  v_lo = std::clamp(v_lo, -vel_clip, -max_vel_limit);
  v_hi = std::clamp(v_hi, max_vel_limit, vel_clip);
  double robot_lo = q_lo[0], robot_hi = q_hi[0];
  for (int j = 1; j < kTurntable; ++j) {
    robot_lo = std::min(robot_lo, q_lo[j]);
    robot_hi = std::max(robot_hi, q_hi[j]);
  }
  const double all_span =
      std::max(robot_hi, q_hi[kTurntable]) - std::min(robot_lo, q_lo[kTurntable]);
  const bool own_turntable_panel = all_span > kOwnPanelFactor * std::max(robot_hi - robot_lo, 1e-3);

  // Panels.
  const int plot_w = kWidth - kLeft - kRight;
  const int avail = kHeight - kPanelsTop - kBottom;
  Panel pos, table, velp;
  pos.x0 = table.x0 = velp.x0 = kLeft;
  pos.w = table.w = velp.w = plot_w;
  pos.t_end = table.t_end = velp.t_end = t_end;
  pos.y0 = kPanelsTop;
  if (own_turntable_panel) {
    const int small = (avail - 2 * kPanelGap) / 5;
    pos.h = velp.h = (avail - 2 * kPanelGap - small) / 2;
    table.h = small;
    table.y0 = pos.y0 + pos.h + kPanelGap;
    velp.y0 = table.y0 + table.h + kPanelGap;
    pos.lo = robot_lo;
    pos.hi = robot_hi;
    table.lo = q_lo[kTurntable];
    table.hi = q_hi[kTurntable];
    PadRange(table.lo, table.hi, 0.02);
  } else {
    pos.h = velp.h = (avail - kPanelGap) / 2;
    velp.y0 = pos.y0 + pos.h + kPanelGap;
    pos.lo = std::min(robot_lo, q_lo[kTurntable]);
    pos.hi = std::max(robot_hi, q_hi[kTurntable]);
  }
  PadRange(pos.lo, pos.hi, 0.02);
  velp.lo = v_lo;
  velp.hi = v_hi;
  PadRange(velp.lo, velp.hi, 0.02);

  Image image = MakeImage(kWidth, kHeight, kBackground);
  const auto spans = ValveSpans(traj, cycle);

  // Title, summary, violations, legend.
  double valve_on_s = 0;
  for (const auto& [a, b] : spans) valve_on_s += b - a;
  DrawText(image, kLeft, 14, "Joint trajectory", kText, 3);
  DrawText(
      image, kLeft, 46,
      absl::StrCat(Fixed(t_end, 3), " s, ", n, " samples at ", Fixed(cycle * 1e3, 3),
                   " ms; valve on ", Fixed(valve_on_s, 2), " s in ", spans.size(),
                   spans.size() == 1 ? " span" : " spans", "; peak |v|/limit ",
                   Fixed(worst_ratio, 2), " (q", worst_axis + 1, " at ", Fixed(worst_t, 3), " s)"),
      kDimText, kTextScale);
  std::size_t vel_over_total = 0, pos_over_total = 0;
  std::string vel_axes, pos_axes;
  for (int j = 0; j < kAxes; ++j) {
    vel_over_total += vel_over[j];
    pos_over_total += pos_over[j];
    if (vel_over[j] > 0) absl::StrAppend(&vel_axes, vel_axes.empty() ? "" : " ", "q", j + 1);
    if (pos_over[j] > 0) absl::StrAppend(&pos_axes, pos_axes.empty() ? "" : " ", "q", j + 1);
  }
  const bool violated = vel_over_total + pos_over_total > 0;
  if (violated) {
    std::string msg = "LIMIT EXCEEDED:";
    if (vel_over_total > 0) {
      absl::StrAppend(&msg, " velocity at ", vel_over_total, " samples (", vel_axes, ")");
    }
    if (pos_over_total > 0) {
      absl::StrAppend(&msg, vel_over_total > 0 ? ";" : "", " position at ", pos_over_total,
                      " samples (", pos_axes, ")");
    }
    absl::StrAppend(&msg, " - marked in red");
    DrawText(image, kLeft, 72, msg, kViolation, kTextScale);
  } else {
    DrawText(image, kLeft, 72,
             "All samples within the velocity and position limits (finite differences)", kText,
             kTextScale);
  }
  {
    const int y = 102;
    int x = kLeft;
    for (int j = 0; j < kAxes; ++j) {
      DrawLine(image, x, y + 7, x + 26, y + 7, kAxisColor[j], 3.0);
      x = DrawText(image, x + 34, y, j == kTurntable ? "q7 turntable" : absl::StrCat("q", j + 1),
                   kText, kTextScale) +
          26;
    }
    FillRect(image, x, y - 2, 26, 18, kValve, 0.6);
    x = DrawText(image, x + 34, y, "valve on", kText, kTextScale) + 26;
    DrawDashedLine(image, x, y + 7, x + 30, y + 7, kDimText, 2.0, 10.0, 6.0);
    x = DrawText(image, x + 38, y, "limit", kText, kTextScale) + 26;
    if (violated) {
      FillCircle(image, x + 8, y + 7, 4.5, kViolation);
      DrawText(image, x + 22, y, "over limit", kViolation, kTextScale);
    }
  }

  const auto time = [&](std::size_t k) { return s[k].t; };
  const auto draw_positions = [&](const Panel& p, int first_axis, int last_axis,
                                  absl::string_view title, bool labels) {
    DrawPanelBase(image, p, title, spans, labels);
    std::vector<int> axes;
    for (int j = first_axis; j <= last_axis; ++j) axes.push_back(j);
    DrawLimits(image, p, limits.pos_min, axes);
    DrawLimits(image, p, limits.pos_max, axes);
    for (int j = first_axis; j <= last_axis; ++j) {
      DrawSeries(
          image, p, n, time, [&](std::size_t k) { return s[k].q[j]; }, kAxisColor[j]);
    }
    for (int j = first_axis; j <= last_axis; ++j) {
      if (pos_over[j] == 0) continue;
      MarkViolations(
          image, p, n, time, [&](std::size_t k) { return s[k].q[j]; },
          [&](double q) { return Excess(q, limits.pos_min[j], limits.pos_max[j]); });
    }
    // Where these axes exceed a velocity limit, ticks on the bottom strip here too.
    for (int j = first_axis; j <= last_axis; ++j) {
      if (vel_over[j] == 0) continue;
      int last_col = -1;
      for (std::size_t k = 0; k + 1 < n; ++k) {
        if (std::abs(vel(k, j)) <= limits.vel[j]) continue;
        const int col = static_cast<int>(std::lround(p.X(vel_time(k))));
        if (col != last_col) MarkStrip(image, p, col);
        last_col = col;
      }
    }
    DrawPanelFrame(image, p);
  };
  if (own_turntable_panel) {
    draw_positions(pos, 0, kTurntable - 1, "Joint positions q1-q6 (rad)", false);
    draw_positions(table, kTurntable, kTurntable, "Turntable position q7 (rad), own scale", false);
  } else {
    draw_positions(pos, 0, kTurntable, "Joint positions q1-q7 (rad)", false);
  }

  std::vector<int> all_axes;
  for (int j = 0; j < kAxes; ++j) all_axes.push_back(j);
  std::string vel_title = "Joint velocities (rad/s), finite differences; dashed: +/- limit";
  bool first_group = true;
  for (const auto& [value, group] : GroupByLimit(limits.vel, all_axes)) {
    absl::StrAppend(&vel_title, first_group ? " " : ", ", AxisNames(group), " ", Fixed(value, 2));
    first_group = false;
  }
  if (vel_clipped) absl::StrAppend(&vel_title, "; clipped at +/-", Fixed(vel_clip, 2));
  DrawPanelBase(image, velp, vel_title, spans, true);
  DrawLimits(image, velp, limits.vel, all_axes, 1.0);
  DrawLimits(image, velp, limits.vel, all_axes, -1.0);
  if (n >= 2) {
    for (int j = 0; j < kAxes; ++j) {
      DrawSeries(
          image, velp, n - 1, vel_time, [&](std::size_t k) { return vel(k, j); }, kAxisColor[j]);
    }
    for (int j = 0; j < kAxes; ++j) {
      if (vel_over[j] == 0) continue;
      MarkViolations(
          image, velp, n - 1, vel_time, [&](std::size_t k) { return vel(k, j); },
          [&](double v) { return std::abs(v) - limits.vel[j]; });
    }
  }
  DrawPanelFrame(image, velp);
  if (marks.min_clearance_sample) {
    const int x = static_cast<int>(velp.X(s[*marks.min_clearance_sample].t));
    DrawDashedLine(image, x, 130, x, velp.y0 + velp.h - 1, kClearanceMark, 2.0, 8.0, 5.0);
    const std::string label =
        absl::StrCat(marks.min_clearance_label, " at ", Fixed(s[*marks.min_clearance_sample].t, 3),
                     " s (dashed violet line)");
    DrawText(image, kTrajectoryPlotWidth - 20 - TextWidth(label, kTextScale), 72, label,
             kClearanceMark, kTextScale);
  }
  const char* caption = "time (s)";
  DrawText(image, kLeft + plot_w / 2 - TextWidth(caption, kTextScale) / 2, velp.y0 + velp.h + 34,
           caption, kText, kTextScale);

  return EncodePng(image);
}

}  // namespace inkcell::motion
