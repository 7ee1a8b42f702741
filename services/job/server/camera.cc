#include "services/job/server/camera.h"

#include <chrono>
#include <filesystem>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/ids.h"

namespace inkcell::job {

absl::StatusOr<ImagePair> DirectoryCamera::Capture(const Job& job, const std::string&,
                                                   const std::atomic<bool>& cancelled) {
  // The ball id becomes a directory name: ids are never paths (common/ids.h).
  if (absl::Status s = ValidateId("ball_id", job.ball_id); !s.ok()) return s;
  const std::filesystem::path base = std::filesystem::path(dir_) / job.ball_id;
  ImagePair p{(base / "before.png").string(), (base / "after.png").string(),
              (base / "after.png.overlay.png").string()};
  const absl::Time deadline = absl::Now() + wait_;
  while (true) {
    if (cancelled.load()) {
      return absl::CancelledError("camera: the job service is stopping");
    }
    std::error_code e1, e2;
    if (std::filesystem::is_regular_file(p.before_path, e1) &&
        std::filesystem::is_regular_file(p.after_path, e2)) {
      return p;
    }
    if (absl::Now() >= deadline) {
      return absl::UnavailableError(absl::StrCat("camera: no images of ball '", job.ball_id,
                                                 "' in ", base.string(), " after ",
                                                 absl::FormatDuration(wait_)));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

}  // namespace inkcell::job
