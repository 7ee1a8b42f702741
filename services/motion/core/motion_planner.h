// The motion stage's planner (DESIGN.md §6, paper §3.1 and §3.8): ink curves in the ball frame →
// a robot + turntable joint trajectory sampled at the bus cycle, within every joint limit.
//
// 1. Path: approach → curves and transitions in ink order → retract, as pen-tip samples in B with
//    a desired speed (ink speed on curves, the plan's speed factors on transitions) and the valve.
// 2. Turntable ("dynamic processing mode"): the table angle follows the pen so that the contact
//    point stays at the azimuth facing the robot, smoothed along the path and weighted by the
//    distance from the table axis (near the axis the azimuth is meaningless and would whip).
// 3. Robot: the pen along the inward normal, its roll about the pen axis fixed to the robot's
//    y axis (the pen is round, so the roll is free: keeping it fixed keeps the wrist quiet), by
//    analytic IK with branch continuity. An unreachable sample is an error naming the point.
// 3b. Collisions (collision_checker.h, the cell's collision model): every path sample of steps
//    2–3 is checked; where a pair comes closer than the cell's clearance, the planner uses its
//    freedom per curve — another turntable azimuth or pen roll for the curve the collision is on
//    (or the one a transition leads to), blended over the transitions so the table and the roll
//    change while the pen is off the ball — and, for the whole path, another IK branch; it takes
//    the first choice that keeps every path sample clear. Rolls are searched only where they
//    can move a body (a pen on the flange axis with round bodies: they turn q6 alone).
// 4. Time law: the fastest speed profile along the path under the desired speeds, every joint's
//    velocity and acceleration limit (both the q'·s̈ and the q''·ṡ² terms) and a path
//    acceleration limit: a forward and a backward pass over the squared speed; then, for jerk,
//    that profile averaged over a window in time (jerk_profile.h), which keeps a constant speed
//    constant, makes s̈ continuous and bounds s⃛ (the pen still stops dead at path corners, now
//    with zero acceleration too). Where a joint limit, not the desired speed, sets the speed, it
//    is reported.
// 5. Sampling at the bus cycle with C² cubic splines of the joints in path length between stops
//    (cubic_spline.h), so joint acceleration has no steps at the path samples; valve commands
//    advanced by the valve's delays so ink starts and stops at the curve ends. Every sample is
//    checked by finite differences against each joint's velocity, acceleration and jerk limit;
//    where one is exceeded the speed and path acceleration there are lowered and 4–5 repeated.
// 6. Every bus-cycle sample is checked for collisions (each proven clear or computed); the first
//    sample closer than the clearance is a FAILED_PRECONDITION naming it.
//
//   auto r = inkcell::motion::PlanMotion(cell, input, options);
//   // r->trajectory (traj.csv), r->report (report.json)
#pragma once

#include <array>
#include <string>
#include <vector>

#include "Eigen/Geometry"
#include "absl/status/statusor.h"
#include "services/motion/core/cell.h"
#include "services/motion/core/collision_checker.h"
#include "services/motion/core/kinematics.h"
#include "services/motion/core/trajectory.h"
#include "services/planning/core/plan.h"

namespace inkcell::motion {

/// Slowest ink speed the planner accepts (mm/s): below it even a small ball's grooves take
/// longer than a trajectory may last (MotionOptions::max_samples), and a request such as 1e-9
/// would size ~1e15 samples.
inline constexpr double kMinInkSpeedMmS = 1.0;
/// Fastest ink speed the planner accepts (mm/s).
inline constexpr double kMaxInkSpeedMmS = 2000.0;
/// Most pen-tip path samples a plan may produce at sample_mm (≈ 2.5 km of path at 0.5 mm).
inline constexpr std::size_t kMaxPathSamples = 5'000'000;

/// What the planner does with collisions (steps 3b and 6).
enum class CollisionPolicy {
  kOff,     ///< not checked
  kReport,  ///< every bus-cycle sample checked and reported (MotionReport::collision); no search
  kRefuse,  ///< the freedom searched for a clear choice; FAILED_PRECONDITION when none is
};

struct MotionOptions {
  /// kRefuse: a trajectory that would bring two bodies closer than the cell's clearance is never
  /// handed out. kReport is for studying a cell whose model is not right yet.
  CollisionPolicy collisions = CollisionPolicy::kRefuse;
  /// Pen speed over the ball surface while inking (recipe), kMinInkSpeedMmS–kMaxInkSpeedMmS.
  double ink_speed_mm_s = 100.0;
  double path_accel_mm_s2 =
      2000.0;  ///< pen acceleration along the path (start, stop, speed changes)
  /// Pen jerk along the path; with path_accel_mm_s2 it sets the smallest smoothing window
  /// (2·accel / jerk).
  double path_jerk_mm_s3 = 100'000.0;
  /// Width of the time law's smoothing window (s); 0: the smallest that bounds the path's jerk
  /// and every axis's (max over axes of 2·acc / jerk limit, at least 2 bus cycles).
  double jerk_window_s = 0.0;
  double approach_mm = 15.0;  ///< approach from / retract to this far along the normal
  double approach_speed_factor = 0.5;
  double limit_margin = 0.97;        ///< use this fraction of each velocity/acceleration limit
  double table_smoothing_mm = 40.0;  ///< σ of the turntable angle's smoothing along the path
  /// Contact azimuth about the table axis, in T. π faces the robot; 3.40 (195°) keeps the
  /// default arm's wrist well away from its singularity (|sin q5| ≈ 0.97 vs 0.04 at 150°).
  double preferred_azimuth_rad = 3.40;
  double sample_mm = 0.5;           ///< path sample spacing for IK and the time law
  double max_joint_step_rad = 0.1;  ///< larger steps between samples: a branch switch (refused)
  double corner_angle_deg = 20.0;   ///< the pen stops where its path turns more than this
  /// Most bus-cycle samples a trajectory may have: 2 M = 2000 s at a 1 ms cycle, ≈ 150 MB in
  /// memory. Checked before anything that size is allocated (RESOURCE_EXHAUSTED).
  std::size_t max_samples = 2'000'000;
  /// Collision avoidance (step 3b): the pen rolls about its axis (rad, added to the fixed roll)
  /// and the turntable azimuth offsets (rad, added to preferred_azimuth_rad), chosen per curve,
  /// and, with try_other_branches, the home branch's wrist and elbow flips (kinematics.h) for
  /// the whole path. Per curve each azimuth in turn, each roll innermost; the first entries are
  /// the preferred choice. 1..16 finite values each, within ±2π.
  std::vector<double> roll_offsets_rad = {0.0,
                                          1.0471975511965976,
                                          -1.0471975511965976,
                                          2.0943951023931953,
                                          -2.0943951023931953,
                                          3.141592653589793};
  std::vector<double> azimuth_offsets_rad = {0.0, 0.35, -0.35, 0.7, -0.7};
  bool try_other_branches = true;
  /// Start and end every trajectory at the cell's park pose (Cell::park): a joint move from it
  /// to the path's start and one from the path's end back to it, checked for collisions with
  /// the rest (step 6): the shortest jerk-limited straight joint move within
  /// park_limit_fraction of every axis's velocity, acceleration and jerk limit
  /// (JerkLimitedJointMove, joint_move.h).
  bool park_moves = true;
  double park_limit_fraction = 0.9;
  /// INVALID_ARGUMENT naming the field: NaN/inf anywhere, ink_speed_mm_s outside
  /// kMinInkSpeedMmS–kMaxInkSpeedMmS, sample_mm outside 0.05–2, max_samples 0, ...
  absl::Status Validate() const;
};

/// What the planner needs from a plan, in the ball frame B (mm).
struct MotionInput {
  std::vector<planning::InkCurve> curves;
  std::vector<planning::Transition> transitions;  ///< transitions[i]: curves[i] → curves[i+1]
  /// Orientation of B in the turntable frame at table angle 0 (from the scan and T_W_S); the
  /// ball centre is the cell's holder (cell.T_T_B's translation).
  Eigen::Matrix3d R_T_B = Eigen::Matrix3d::Identity();
  /// The scan's fitted sphere radius (mm), for the ball's collision body; 0: the largest
  /// distance of a curve point from the centre (the grooves lie at or below the surface, so that
  /// is at most the radius), said in MotionReport::ball_radius_source.
  double ball_radius_mm = 0;
};

/// A stretch of the path where a joint limit, not the desired speed, set the speed.
struct LimitBinding {
  double t_start_s = 0, t_end_s = 0;
  int axis = 0;            ///< 0–6 (6 = turntable)
  std::string kind;        ///< "vel", "acc" or "jerk"
  std::string where;       ///< e.g. "ring-1 at 312.5 mm"
  double speed_ratio = 1;  ///< lowest achieved / desired speed in the stretch
};

struct MotionReport {
  double cycle_time_s = 0;  ///< the whole trajectory, the park moves included
  /// The moves from the park pose to the path's start and from its end back (0 without them).
  double park_in_s = 0, park_out_s = 0;
  /// Park moves (0..2) made in two legs through a via pose (the home pose, or the arm's and
  /// the wrist's joints one after the other) because the direct one came closer than the
  /// clearance.
  int park_moves_via = 0;
  double inked_length_mm = 0;
  double ink_speed_mm_s = 0;
  double transition_length_mm = 0;
  double lower_bound_s = 0;  ///< inked length / ink speed + transitions at their own speeds
  std::array<double, kAxes> vel_limits{}, acc_limits{}, jerk_limits{};
  /// From finite differences of the samples (jerk: the third difference over one cycle).
  std::array<double, kAxes> max_vel{}, max_acc{}, max_jerk{};
  double max_vel_ratio = 0, max_acc_ratio = 0, max_jerk_ratio = 0;
  double jerk_window_s = 0;          ///< the time law's smoothing window used
  double table_travel_rad = 0;       ///< total turntable rotation
  double min_wrist_singularity = 1;  ///< smallest |sin q5| along the path
  std::vector<LimitBinding> bindings;
  std::size_t path_samples = 0;
  std::size_t corner_stops = 0;  ///< path corners where the pen comes to a stop
  /// Collisions, over every bus-cycle sample: each checked pair's smallest distance (and the
  /// sample: index into Trajectory::samples), the cell's clearance, the closest pair.
  std::vector<PairClearance> clearances;
  double clearance_mm = 0;
  double min_clearance_mm = 0;     ///< the closest pair's distance
  std::string min_clearance_pair;  ///< "pen / holder"
  std::size_t min_clearance_sample = 0;
  double min_clearance_t_s = 0;
  std::string min_clearance_where;    ///< e.g. "curve 3 'ring-1' at 41.5 mm of 216.0 mm"
  double ball_radius_mm = 0;          ///< of the fitted sphere (the body is this − the margin)
  std::string ball_radius_source;     ///< "scan" or "curves" (MotionInput::ball_radius_mm)
  std::size_t collision_queries = 0;  ///< pair distances computed over all checks
  double collision_check_ms = 0;      ///< time spent checking (path and bus samples)
  /// The first bus-cycle sample closer than the clearance, as the refusal would say it (empty:
  /// none, or not checked); with CollisionPolicy::kRefuse the plan is refused instead.
  std::string collision;
  /// The choice that keeps the path clear (step 3b; the preferred one when none does): per
  /// curve (ink order) the pen roll and table azimuth offset, curve 0's also in the scalars; the
  /// IK branch; how many choices were solved.
  std::vector<double> curve_roll_offsets_rad, curve_azimuth_offsets_rad;
  double roll_offset_rad = 0, azimuth_offset_rad = 0;
  int ik_branch = 0;
  std::size_t avoidance_candidates = 0;
};

/// One path sample (for checks and plots): target in B and the joints found.
struct PathSample {
  Eigen::Vector3d p_B;   ///< pen tip target, mm
  Eigen::Vector3d n_B;   ///< outward normal (pen axis = −n)
  double s_mm = 0;       ///< path length from the start
  double t_s = 0;        ///< time the pen is there (on the jerk-smoothed profile)
  double v_desired = 0;  ///< mm/s
  double v = 0;          ///< planned speed there (the jerk-smoothed profile's), mm/s
  bool ink = false;      ///< on a curve (valve open)
  bool limited = false;  ///< speed set by a joint limit
  std::array<double, kAxes> q{};
};

struct MotionResult {
  Trajectory trajectory;
  MotionReport report;
  std::vector<PathSample> path;
};

/// The pose a trajectory ending at `end` returns to: `park` with the table at the park angle's
/// whole turn nearest the end (kept at the park angle when that turn is outside the table's
/// limits), so that the next ball's trajectory, which starts at the park pose, starts there.
AxisState EndParkPose(const AxisState& park, const AxisLimits& limits, const AxisState& end);

/// INVALID_ARGUMENT for bad options/input; OUT_OF_RANGE naming the point when a pose is not
/// reachable within the joint limits or needs a branch switch (for every avoidance choice; the
/// preferred choice's error is returned). FAILED_PRECONDITION when no choice keeps the cell's
/// clearance: "collision at trajectory sample K (t = T s), curve C 'NAME' at X mm of L mm
/// (path S mm): 'A' and 'B' are D mm apart, under the cell's clearance of E mm; ...", the first
/// such sample of the preferred choice that can be reached. RESOURCE_EXHAUSTED, before the
/// memory is allocated, when the path would need more than kMaxPathSamples samples or the
/// trajectory more than options.max_samples bus cycles (too slow an ink speed or speed factor
/// for the plan's length): the message names the duration and the limit.
absl::StatusOr<MotionResult> PlanMotion(const Cell& cell, const MotionInput& input,
                                        const MotionOptions& options);

/// Builds the input from a plan as the planning stage writes it (curves and transitions in the
/// scan frame S, T_S_B, the sphere centre in S) and the scanner placement T_W_S (the plan's
/// calibration, or the cell's). FAILED_PRECONDITION when the scanned ball centre is more than
/// `holder_tolerance_mm` from the cell's ball holder: the scan was not made in this cell.
absl::StatusOr<MotionInput> MotionInputFromScanFrame(
    const Cell& cell, std::vector<planning::InkCurve> curves_S,
    std::vector<planning::Transition> transitions_S, const Eigen::Isometry3d& T_S_B,
    const Eigen::Isometry3d& T_W_S, double holder_tolerance_mm = 10.0);

/// The same from a plan still in the ball frame B (as PlanInkPath returns it), with T_S_B from the
/// scan stage: no round trip through the scan frame.
absl::StatusOr<MotionInput> MotionInputFromBallFrame(
    const Cell& cell, std::vector<planning::InkCurve> curves_B,
    std::vector<planning::Transition> transitions_B, const Eigen::Isometry3d& T_S_B,
    const Eigen::Isometry3d& T_W_S, double holder_tolerance_mm = 10.0);

// PenTipW and BallInWorld: kinematics.h.

}  // namespace inkcell::motion
