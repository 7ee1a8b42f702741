#include "services/motion/execution/trajectory_store.h"

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "common/atomic_dir.h"
#include "common/client_text.h"
#include "common/file_util.h"
#include "common/retention.h"
#include "common/sha256.h"
#include "common/status_macros.h"
#include "nlohmann/json.hpp"

namespace inkcell::motion_exec {

namespace fs = std::filesystem;

absl::Status TrajectoryStoreOptions::Validate() const {
  if (dir.empty()) return absl::InvalidArgumentError("trajectory store dir: empty");
  if (!(cycle_ms >= 0.125 && cycle_ms <= 100)) {
    return absl::InvalidArgumentError(
        absl::StrCat("cycle_ms: ", cycle_ms, " is outside 0.125–100"));
  }
  if (max_samples < 1000 || max_samples > 50'000'000) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_trajectory_samples: ", max_samples, " is outside 1000–50000000"));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<TrajectoryStore>> TrajectoryStore::Open(
    const TrajectoryStoreOptions& options, const motion::Cell& cell) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  std::error_code e;
  fs::create_directories(options.dir, e);
  if (e) {
    return absl::PermissionDeniedError(
        absl::StrCat("data_dir: cannot create ", options.dir, ": ", e.message()));
  }
  return std::unique_ptr<TrajectoryStore>(new TrajectoryStore(options, cell));
}

absl::Status TrajectoryStore::CheckId(absl::string_view field, absl::string_view id) {
  if (id.empty() || id.size() > 128) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": must be 1–128 characters"));
  }
  for (char c : id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '-' || c == '_' || c == '.';
    if (!ok || id == "." || id == "..") {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ": '", ClientText(id), "' has a character outside [A-Za-z0-9._-]"));
    }
  }
  return absl::OkStatus();
}

absl::Status TrajectoryStore::CheckRequest(const TrajectoryRequest& r) {
  if (absl::Status s = CheckId("plan_id", r.plan_id); !s.ok()) return s;
  // 0 = the default; otherwise a real pen speed. NaN and ±inf fail both comparisons.
  if (r.ink_speed_mm_s != 0 && !(r.ink_speed_mm_s >= motion::kMinInkSpeedMmS &&
                                 r.ink_speed_mm_s <= kMaxRequestInkSpeedMmS)) {
    return absl::InvalidArgumentError(
        absl::StrCat("ink_speed_mm_s: ", r.ink_speed_mm_s, " mm/s is outside ",
                     motion::kMinInkSpeedMmS, "–", kMaxRequestInkSpeedMmS,
                     " mm/s (0 = the default, ", motion::MotionOptions().ink_speed_mm_s, " mm/s)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<StoredTrajectory> TrajectoryStore::GetOrPlan(
    const TrajectoryRequest& r,
    const std::function<absl::StatusOr<motion::MotionInput>()>& read_input) {
  if (absl::Status s = CheckRequest(r); !s.ok()) return s;
  motion::MotionOptions mo;
  mo.max_samples = options_.max_samples;
  if (r.ink_speed_mm_s > 0) mo.ink_speed_mm_s = r.ink_speed_mm_s;
  StoredTrajectory out;
  out.id = absl::StrCat("T-", Sha256Hex(absl::StrCat(r.plan_id, "|", mo.ink_speed_mm_s, "|",
                                                     cell_.name, "|", options_.cycle_ms))
                                  .substr(0, 16));
  const fs::path dir = fs::path(options_.dir) / out.id;
  const fs::path report_path = dir / "report.json";
  out.csv_path = (dir / "traj.csv").string();
  std::error_code ec;
  // Planned before: the same answer, its lease renewed first so the janitor does not take it
  // before the job executes it (gone meanwhile: planned anew).
  const absl::Status touched = TouchArtifact(options_.dir, out.id);
  if (!touched.ok() && !absl::IsNotFound(touched)) return touched;
  if (touched.ok() && fs::is_regular_file(report_path, ec)) {
    absl::StatusOr<std::string> text = ReadFileToString(report_path.string(), 1 << 20);
    const nlohmann::json j =
        text.ok() ? nlohmann::json::parse(*text, nullptr, false) : nlohmann::json();
    if (j.is_object()) {
      out.cycle_time_s = j.value("cycle_time_s", 0.0);
      out.samples = j.value("samples", std::uint64_t{0});
      out.cycle_s = j.value("cycle_s", 0.0);
      out.park_in_s = j.value("park_in_s", 0.0);
      out.park_out_s = j.value("park_out_s", 0.0);
      return out;
    }
  }
  absl::StatusOr<motion::MotionInput> input = read_input();
  if (!input.ok()) return input.status();
  const absl::Time t0 = absl::Now();
  absl::StatusOr<motion::MotionResult> m = motion::PlanMotion(cell_, *input, mo);
  if (!m.ok()) return m.status();
  const double plan_ms = absl::ToDoubleMilliseconds(absl::Now() - t0);
  // report.json marks the trajectory as complete; both appear in one rename (atomic_dir.h), so
  // a full disk or a crash leaves no traj.csv without its report. A directory without a report
  // (left by an older build) is replaced.
  const motion::MotionReport& rep = m->report;
  // The collisions as checked: the smallest distance of every checked body pair, the closest
  // pair and where, and the first sample under the clearance (kReport: said, not refused).
  nlohmann::json pairs = nlohmann::json::array();
  for (const motion::PairClearance& c : rep.clearances) {
    pairs.push_back({{"a", c.a},
                     {"b", c.b},
                     {"min_mm", c.min_mm},
                     {"sample", c.sample},
                     {"t_s", m->trajectory.samples[c.sample].t}});
  }
  const nlohmann::json report = {{"cycle_time_s", rep.cycle_time_s},
                                 {"park_in_s", rep.park_in_s},
                                 {"park_out_s", rep.park_out_s},
                                 {"lower_bound_s", rep.lower_bound_s},
                                 {"samples", m->trajectory.samples.size()},
                                 {"cycle_s", m->trajectory.cycle_s},
                                 {"inked_length_mm", rep.inked_length_mm},
                                 {"plan_id", r.plan_id},
                                 {"plan_ms", plan_ms},
                                 {"collisions",
                                  {{"clearance_mm", rep.clearance_mm},
                                   {"ball_radius_mm", rep.ball_radius_mm},
                                   {"ball_radius_source", rep.ball_radius_source},
                                   {"min_clearance_mm", rep.min_clearance_mm},
                                   {"min_clearance_pair", rep.min_clearance_pair},
                                   {"min_clearance_t_s", rep.min_clearance_t_s},
                                   {"min_clearance_where", rep.min_clearance_where},
                                   {"first_collision", rep.collision},
                                   {"pairs", pairs}}}};
  absl::StatusOr<Published> published = PublishDirectory(
      options_.dir, out.id,
      [&](const std::string& tmp) -> absl::Status {
        INKCELL_RETURN_IF_ERROR(motion::WriteTrajectoryCsv(tmp + "/traj.csv", m->trajectory));
        return WriteFileAtomic(tmp + "/report.json", report.dump(2) + "\n");
      },
      {.replace = true});
  if (!published.ok()) return published.status();
  out.cycle_time_s = m->report.cycle_time_s;
  out.samples = m->trajectory.samples.size();
  out.cycle_s = m->trajectory.cycle_s;
  out.park_in_s = rep.park_in_s;
  out.park_out_s = rep.park_out_s;
  out.plan_ms = plan_ms;
  return out;
}

absl::StatusOr<motion::Trajectory> TrajectoryStore::Load(absl::string_view trajectory_id) const {
  if (absl::Status s = CheckId("trajectory_id", trajectory_id); !s.ok()) return s;
  const fs::path path = fs::path(options_.dir) / std::string(trajectory_id) / "traj.csv";
  // Executed now: its lease is renewed like a reuse's (NOT_FOUND is reported by the read below).
  (void)TouchArtifact(options_.dir, std::string(trajectory_id));
  absl::StatusOr<motion::Trajectory> traj =
      motion::ReadTrajectoryCsv(path.string(), {.max_rows = options_.max_samples});
  if (!traj.ok() && traj.status().code() == absl::StatusCode::kNotFound) {
    return absl::NotFoundError(
        absl::StrCat("trajectory_id: no trajectory '", ClientText(trajectory_id), "'"));
  }
  return traj;
}

}  // namespace inkcell::motion_exec
