// The simulated inspection camera of a cell run: it watches the job service for jobs whose ball
// was just executed and, for each, renders the before/after images a fixed camera would take —
// from the simulator's truth of the ball (pattern, radius, pose) and the drives' recorded
// feedback (forward kinematics → where the pen really put ink) — into
// DIR/<ball_id>/{before,after}.png, where the job service's DirectoryCamera picks them up, and
// beside them truth.json: the pair's true coverage and overflow over the inspected disc (what a
// real camera cannot know; tests and the demo hold the cell's inspection to it).
// As a camera station does, it takes the before view while the ball is scanned, planned or
// being inked (a job seen SCANNED, PLANNED or EXECUTING), so only the after view is left to
// render once the ball is inked. A real cell has a real camera writing the same files.
//
//   SimCamera cam(job_channel, {.dir = "work/camera"});
//   cam.Start();   // a thread; Stop() or the destructor ends it
#pragma once

#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>

#include "absl/status/status.h"
#include "grpcpp/channel.h"
#include "services/inspection/core/groove_model.h"

namespace inkcell::cell {

struct SimCameraOptions {
  std::string dir;                 ///< DIR/<ball_id>/{before,after}.png
  int width = 1296, height = 972;  ///< image size, px (half the paper's 2592 × 1944 camera)
  double poll_s = 0.1;             ///< how often the job service is asked
  /// The motion service's data dir (DATA/motion), optional. When set, a job that is EXECUTED
  /// without a feedback record of its own — an IN_DOUBT job an operator resolved as inked — is
  /// rendered from the feedback of its operation in DIR/ops (what a stopped execution did), or
  /// as an un-inked ball when the motion service never ran it. Unset: such jobs are skipped.
  std::string motion_data_dir;
  /// Keep each ball's before view by the SHA-256 of its truth JSON and use it again for every
  /// later ball with the same truth (a run that reuses a few scans: a soak). The before view is a
  /// seeded, pure function of the truth and these options, so the images are the same as
  /// rendered afresh; the after view is always rendered from the ball's own feedback.
  bool reuse_before_views = false;
  /// The station camera's calibration (what inkcell-inspectd --camera-calibration reads): the
  /// views are rendered through it, with the ball where the cell holds it for the photos (the
  /// turntable at the park angle, the ball as scanned: the truth's T_S_B) — as a fixed camera in
  /// the cell sees each ball, one side or another. Its size replaces width × height. Unset: a
  /// camera placed relative to the ball's own frame (every ball seen from the same side of its
  /// pattern).
  std::optional<inspection::CameraCalibration> calibration;
  /// How far the real camera is from its calibration: turned calibration_error_deg about an
  /// oblique axis through its centre and shifted calibration_error_mm (fixed directions).
  double calibration_error_deg = 0, calibration_error_mm = 0;
};

/// The simulated station's camera calibration for the default cell (motion::DefaultCell()):
/// width × height px, focal length 1.6 × width, looking at the ball's centre at the park angle
/// from the far side of the turntable from the robot and above it (direction (1, 0.9, 0.7) in
/// W), at the distance that makes a 110.25 mm ball 0.75 of the image height.
inspection::CameraCalibration DefaultStationCamera(int width = 1296, int height = 972);

class SimCamera {
 public:
  SimCamera(std::shared_ptr<grpc::Channel> job_service, SimCameraOptions options);
  ~SimCamera();  ///< Stop()s
  void Start();
  void Stop();
  /// The job service moved (restarted on another address): ask this channel from now on.
  void SetJobService(std::shared_ptr<grpc::Channel> job_service);
  /// Images rendered so far, and the first error met (OK when none).
  int rendered() const { return rendered_.load(); }
  /// Before views taken from reuse_before_views' memory instead of rendered.
  int reused_before_views() const { return reused_.load(); }
  absl::Status last_error() const;

  /// Renders one ball's pair: `truth_path` the simulator's truth JSON, `feedback_csv` the
  /// execution's feedback (empty: nothing was inked). Writes before.png, then after.png (each
  /// atomically).
  static absl::Status RenderBall(const std::string& truth_path, const std::string& feedback_csv,
                                 const std::string& out_dir, const SimCameraOptions& options);

 private:
  struct BeforeView;  // a ball's model and its before view, rendered ahead (sim_camera.cc)
  /// The before view of the ball of `scan_path` (rendered, or reused); null when its truth or
  /// view fails (the ball is then rendered whole when inked, which reports the error).
  std::shared_ptr<const BeforeView> BeforeFor(const std::string& scan_path);

  void Run();

  /// The feedback CSV of `job_id`'s execution from the motion service's operation records
  /// ("" when it has none).
  std::string FeedbackFromOps(const std::string& job_id) const;

  std::shared_ptr<grpc::Channel> channel_;  // guarded by mu_
  int channel_gen_ = 0;                     // guarded by mu_; bumped by SetJobService
  SimCameraOptions options_;
  std::atomic<bool> stop_{false};
  std::atomic<int> rendered_{0}, reused_{0};
  std::set<std::string> done_;  // job ids rendered (touched by the thread only)
  std::map<std::string, std::shared_ptr<const BeforeView>> before_;  // by job id (the thread)
  // reuse_before_views: by the truth JSON's SHA-256 (the thread only).
  std::map<std::string, std::shared_ptr<const BeforeView>> by_truth_;
  mutable std::mutex mu_;
  absl::Status last_error_;
  std::thread thread_;
};

/// The simulator's truth file next to a scan written by `inkcell simulate-scan` (PREFIX.ply →
/// PREFIX.truth.json).
std::string TruthPathForScan(const std::string& scan_path);

}  // namespace inkcell::cell
