// The trajectory store: a plan made into a joint trajectory once, kept under an id derived from
// what determines it (plan id, ink speed, cell, bus cycle), so asking again returns the same
// trajectory without planning it again; and the trajectories read back for execution.
//
// Layout under options.dir: <trajectory_id>/{traj.csv,report.json}.
//
//   INKCELL_ASSIGN_OR_RETURN(auto store, TrajectoryStore::Open({.dir = "data/trajectories"},
//   cell)); INKCELL_ASSIGN_OR_RETURN(StoredTrajectory t, store->GetOrPlan({.plan_id = "P-1"},
//                                                                 [&] { return ReadInput(); }));
//   INKCELL_ASSIGN_OR_RETURN(motion::Trajectory traj, store->Load(t.id));
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/motion/core/cell.h"
#include "services/motion/core/motion_planner.h"
#include "services/motion/core/trajectory.h"

namespace inkcell::motion_exec {

/// Fastest ink speed a request may ask for (mm/s); the planner itself accepts up to
/// motion::kMaxInkSpeedMmS.
inline constexpr double kMaxRequestInkSpeedMmS = 1000;

struct TrajectoryStoreOptions {
  std::string dir = {};   ///< the store's directory (created)
  double cycle_ms = 1.0;  ///< bus cycle the trajectories are sampled at, ms
  /// Longest trajectory planned or read, in bus cycles (2 M = 2000 s at 1 ms); beyond it
  /// RESOURCE_EXHAUSTED, checked before the memory is allocated.
  std::size_t max_samples = 2'000'000;
  /// INVALID_ARGUMENT naming the field: empty dir, cycle_ms outside 0.125–100, max_samples
  /// outside 1000–50000000.
  absl::Status Validate() const;
};

struct TrajectoryRequest {
  std::string plan_id = {};
  double ink_speed_mm_s = 0;  ///< 0 = the planner's default; else 1–1000 mm/s
};

struct StoredTrajectory {
  std::string id = {};        ///< "T-" + 16 hex digits
  std::string csv_path = {};  ///< DIR/<id>/traj.csv
  double cycle_time_s = 0;
  std::uint64_t samples = 0;
  double cycle_s = 0;
  /// The park moves inside the trajectory (report.json's park_in_s, park_out_s), s.
  double park_in_s = 0, park_out_s = 0;
  std::optional<double> plan_ms;  ///< set when planned by this call (not found stored)
};

class TrajectoryStore {
 public:
  /// Creates the directory. INVALID_ARGUMENT from Validate, PERMISSION_DENIED when the
  /// directory cannot be created.
  static absl::StatusOr<std::unique_ptr<TrajectoryStore>> Open(
      const TrajectoryStoreOptions& options, const motion::Cell& cell);

  /// Ids we hand out and accept as path components: 1–128 of [A-Za-z0-9._-], not "." or "..".
  /// INVALID_ARGUMENT naming `field`.
  static absl::Status CheckId(absl::string_view field, absl::string_view id);
  /// The request's own checks (plan id, ink speed; NaN and ±inf refused): INVALID_ARGUMENT.
  static absl::Status CheckRequest(const TrajectoryRequest& request);

  /// The stored trajectory of `request`, or plans it from `read_input()` (called only then) and
  /// stores it. CheckRequest's errors; RESOURCE_EXHAUSTED for a trajectory longer than
  /// max_samples (before it is sampled); read_input's and the planner's errors.
  absl::StatusOr<StoredTrajectory> GetOrPlan(
      const TrajectoryRequest& request,
      const std::function<absl::StatusOr<motion::MotionInput>()>& read_input);

  /// Reads a stored trajectory. INVALID_ARGUMENT for a bad id; NOT_FOUND naming the id;
  /// RESOURCE_EXHAUSTED / INVALID_ARGUMENT from the CSV reader.
  absl::StatusOr<motion::Trajectory> Load(absl::string_view trajectory_id) const;

  const TrajectoryStoreOptions& options() const { return options_; }

 private:
  TrajectoryStore(TrajectoryStoreOptions options, const motion::Cell& cell)
      : options_(std::move(options)), cell_(cell) {}
  TrajectoryStoreOptions options_;
  const motion::Cell& cell_;  // outlives the store (its owner's)
};

}  // namespace inkcell::motion_exec
