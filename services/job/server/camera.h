// Where the job service gets a ball's before/after images for inspection. A real cell's camera
// writes them as files; in simulation a rendering camera makes them from the ball model and the
// executed path (the drives' recorded feedback). Either way the inspection service receives
// real image files.
//
//   std::unique_ptr<Camera> cam = ...;
//   absl::StatusOr<ImagePair> p = cam->Capture(job, execution_json, cancelled);
#pragma once

#include <atomic>
#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "services/job/core/job_store.h"

namespace inkcell::job {

struct ImagePair {
  std::string before_path;   ///< image of the ball before inking
  std::string after_path;    ///< the same view after inking
  std::string overlay_path;  ///< where the inspection overlay of this pair goes
};

class Camera {
 public:
  virtual ~Camera() = default;
  /// Images of `job`'s ball. `execution_json` is the job's "execution" artifact (it names the
  /// feedback record). INVALID_ARGUMENT for a ball id that is not an id (common/ids.h);
  /// NOT_FOUND when the images do not exist; UNAVAILABLE when the camera is not reachable;
  /// CANCELLED as soon as `cancelled` is true (shutdown).
  virtual absl::StatusOr<ImagePair> Capture(const Job& job, const std::string& execution_json,
                                            const std::atomic<bool>& cancelled) = 0;
};

/// A camera that writes `DIR/<ball_id>/before.png` and `DIR/<ball_id>/after.png` (each complete
/// when it appears: written to a temporary name and renamed); the overlay goes to
/// `DIR/<ball_id>/after.png.overlay.png`. Every path stays beneath DIR: the ball id is checked
/// to be an id (never "..", never a path) before it names a directory. Capture waits up to
/// `wait` for both images, then says UNAVAILABLE (the job service retries; the camera may be
/// slow).
class DirectoryCamera final : public Camera {
 public:
  DirectoryCamera(std::string dir, absl::Duration wait) : dir_(std::move(dir)), wait_(wait) {}
  absl::StatusOr<ImagePair> Capture(const Job& job, const std::string& execution_json,
                                    const std::atomic<bool>& cancelled) override;

 private:
  std::string dir_;
  absl::Duration wait_;
};

}  // namespace inkcell::job
