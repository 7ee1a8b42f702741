// inkcell-inspectd: the inspection service daemon (inkcell.v1.InspectionService): before/after
// images of a ball → coverage, overflow, pass/fail. See common/rpc/flags.h for the shared flags
// and common/rpc/daemon_main.h for start-up, shutdown and exit statuses.
//
//   inkcell-inspectd --listen 127.0.0.1:7004
#include <string>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "common/allocator_tuning.h"
#include "common/rpc/daemon_main.h"
#include "services/inspection/server/inspection_service.h"

ABSL_FLAG(std::string, file_root, inkcell::inspection_server::InspectionServiceOptions{}.file_root,
          "image, recipe and overlay paths are opened beneath this directory only (default "
          "inkcell-data/files, created)");
ABSL_FLAG(std::string, model, inkcell::inspection_server::InspectionServiceOptions{}.model_path,
          "ONNX segmentation model (empty: classical segmentation)");
ABSL_FLAG(std::string, camera_calibration, "",
          "the station camera's calibration JSON ({width, height, fx, fy, cx, cy, T_W_C}: px, "
          "and its pose in the robot base frame W, mm): requests carrying the scan's grooves and "
          "the ball's pose in the cell (what the job service sends) are judged against the "
          "grooves projected through it. Empty: such requests are judged from the images alone");

int main(int argc, char** argv) {
  // Large images/clouds: freed memory kept in the process, so only the first request faults
  // its pages in (see common/allocator_tuning.h; the images set GLIBC_TUNABLES for huge pages).
  inkcell::KeepFreedMemoryInProcess();
  inkcell::rpc::ServerOptions defaults;
  defaults.listen = "127.0.0.1:7004";
  inkcell::rpc::Daemon daemon(
      "inkcell-inspectd",
      "The inspection service: before/after images of a ball -> registration, groove and ink "
      "masks, coverage, overflow and pass/fail against the recipe (inkcell.v1.InspectionService).",
      "inkcell-inspectd --listen 127.0.0.1:7004 --file-root /data/inspection/files", defaults);
  if (std::optional<int> exit = daemon.ParseFlags(argc, argv)) return *exit;
  inkcell::inspection_server::InspectionServiceOptions options;
  options.file_root = absl::GetFlag(FLAGS_file_root);
  options.model_path = absl::GetFlag(FLAGS_model);
  if (const std::string cal = absl::GetFlag(FLAGS_camera_calibration); !cal.empty()) {
    absl::StatusOr<inkcell::inspection::CameraCalibration> c =
        inkcell::inspection::ReadCameraCalibration(cal);
    if (!c.ok()) {
      return daemon.Fail(absl::Status(
          c.status().code(), absl::StrCat("--camera-calibration: ", c.status().message())));
    }
    options.camera_calibration = *c;
  }
  if (absl::Status s = inkcell::inspection_server::PrepareFileRoot(options); !s.ok()) {
    return daemon.Fail(s);
  }
  auto server = daemon.CreateServer();
  if (!server.ok()) return daemon.Fail(server.status());
  (*server)->AddService(
      inkcell::inspection_server::MakeInspectionService(options, &(*server)->pool()),
      inkcell::inspection_server::kInspectionServiceName,
      inkcell::inspection_server::InspectionServiceRoles());
  (*server)->WatchFreeSpace(options.file_root);  // overlays are written beneath it
  return daemon.Serve(**server);
}
