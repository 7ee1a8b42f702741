// Where the job service gets a ball's before/after images for inspection. A real cell's camera
// writes them as files; in simulation a rendering camera makes them from the ball model and the
// executed path (the drives' recorded feedback). Either way the inspection service receives
// real image files.
//
//   std::unique_ptr<Camera> cam = ...;
//   absl::StatusOr<ImagePair> p = cam->Capture(job, execution_json);
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "services/job/core/job_store.h"

namespace inkcell::job {

struct ImagePair {
  std::string before_path;  ///< image of the ball before inking
  std::string after_path;   ///< the same view after inking
};

class Camera {
 public:
  virtual ~Camera() = default;
  /// Images of `job`'s ball. `execution_json` is the job's "execution" artifact (it names the
  /// feedback record). NOT_FOUND when the images do not exist; UNAVAILABLE when the camera is
  /// not reachable.
  virtual absl::StatusOr<ImagePair> Capture(const Job& job, const std::string& execution_json) = 0;
};

/// A camera that writes `DIR/<ball_id>/before.png` and `DIR/<ball_id>/after.png` (each complete
/// when it appears: written to a temporary name and renamed). Capture waits up to `wait` for
/// both, then says UNAVAILABLE (the job service retries; the camera may be slow).
class DirectoryCamera final : public Camera {
 public:
  DirectoryCamera(std::string dir, absl::Duration wait) : dir_(std::move(dir)), wait_(wait) {}
  absl::StatusOr<ImagePair> Capture(const Job& job, const std::string& execution_json) override;

 private:
  std::string dir_;
  absl::Duration wait_;
};

}  // namespace inkcell::job
