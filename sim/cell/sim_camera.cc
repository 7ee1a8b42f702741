#include "sim/cell/sim_camera.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <numbers>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "common/sha256.h"
#include "common/status_macros.h"
#include "grpcpp/client_context.h"
#include "inkcell/v1/job.grpc.pb.h"
#include "nlohmann/json.hpp"
#include "services/inspection/core/image_io.h"
#include "services/motion/core/cell.h"
#include "sim/render/execution_path.h"
#include "sim/render/renderer.h"
#include "sim/scan/scan_simulator.h"

namespace inkcell::cell {

std::string TruthPathForScan(const std::string& scan_path) {
  std::string p = scan_path;
  if (absl::EndsWith(p, ".ply")) p.resize(p.size() - 4);
  return p + ".truth.json";
}

// What a ball's pair needs besides its ink, read and rendered once, ahead of inking.
struct SimCamera::BeforeView {
  render::BallModel model;
  Eigen::Isometry3d T_S_B;
  render::RenderedView view;
};

namespace {

struct Ball {
  render::BallModel model;
  Eigen::Isometry3d T_S_B;
};

absl::StatusOr<Ball> LoadBall(const std::string& truth_path) {
  absl::StatusOr<std::string> text = ReadFileToString(truth_path);
  if (!text.ok()) return text.status();
  absl::StatusOr<sim::ScanTruth> truth = sim::TruthFromJson(*text);
  if (!truth.ok()) return truth.status();
  absl::StatusOr<sim::GroovePattern> pattern = sim::ParseGroovePattern(truth->pattern);
  if (!pattern.ok()) return pattern.status();
  return Ball{render::BallFromPattern(*pattern, truth->radius_mm, truth->groove_width_mm),
              truth->T_S_B};
}

// The cell the simulation runs (motion::DefaultCell()), built once.
const motion::Cell& SimCell() {
  static const motion::Cell cell = motion::DefaultCell();
  return cell;
}

// The pair's options for a ball at T_S_B (the truth's).
absl::StatusOr<render::PairOptions> PairFor(const SimCameraOptions& options,
                                            const Eigen::Isometry3d& T_S_B) {
  render::PairOptions o;
  o.camera.width = options.width;
  o.camera.height = options.height;
  if (!options.calibration) return o;
  const inspection::CameraCalibration& cal = *options.calibration;
  const motion::Cell& cell = SimCell();
  // The real camera, a little off its calibration.
  const Eigen::Isometry3d error =
      Eigen::Translation3d(options.calibration_error_mm *
                           Eigen::Vector3d(0.5, 0.7, -0.5).normalized()) *
      Eigen::AngleAxisd(options.calibration_error_deg * std::numbers::pi / 180,
                        Eigen::Vector3d(0.6, -0.3, 0.74).normalized());
  inspection::CameraCalibration real = cal;
  real.T_W_C = cal.T_W_C * error;
  INKCELL_ASSIGN_OR_RETURN(const inspection::CameraModel m,
                           real.ModelFor(motion::BallInCell(cell, cell.T_W_S, T_S_B,
                                                            cell.park[motion::kTurntableAxis])));
  o.camera.width = cal.width;
  o.camera.height = cal.height;
  o.fixed_camera = render::Camera{.width = cal.width,
                                  .height = cal.height,
                                  .fx = m.fx,
                                  .fy = m.fy,
                                  .cx = m.cx,
                                  .cy = m.cy,
                                  .T_C_B = m.T_C_B};
  return o;
}

// The pair of `ball` inked along `feedback_csv` (empty: not inked) into out_dir; `before` (may be
// null) is its before view rendered ahead.
absl::Status RenderAndWrite(const render::BallModel& model, const Eigen::Isometry3d& T_S_B,
                            const render::RenderedView* before, const std::string& feedback_csv,
                            const std::string& out_dir, const SimCameraOptions& options) {
  absl::StatusOr<render::InkPath> path = render::InkPath{};  // no feedback: nothing inked
  if (!feedback_csv.empty()) {
    path = render::PathFromFeedbackCsv(feedback_csv, SimCell(), T_S_B, model.radius_mm, {});
    if (!path.ok()) return path.status();
  }
  INKCELL_ASSIGN_OR_RETURN(const render::PairOptions pair_options, PairFor(options, T_S_B));
  absl::StatusOr<render::RenderedPair> pair =
      render::RenderPair(model, *path, pair_options, before);
  if (!pair.ok()) return pair.status();
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  // before first, after last: the job service starts once both exist. Between them what a real
  // camera cannot write: the pair's truth over the inspected disc, to hold the cell's
  // inspection to.
  absl::Status s = inspection::WritePhoto(out_dir + "/before.png", pair->before);
  if (!s.ok()) return s;
  const inspection::RegionMetrics& t = pair->truth.roi;
  s = WriteFileAtomic(out_dir + "/truth.json",
                      nlohmann::json{{"coverage", t.coverage},
                                     {"overflow_of_ink", t.overflow_of_ink},
                                     {"overflow_of_groove", t.overflow_of_groove},
                                     {"groove_px", t.groove_px},
                                     {"ink_px", t.ink_px}}
                              .dump() +
                          "\n");
  if (!s.ok()) return s;
  return inspection::WritePhoto(out_dir + "/after.png", pair->after);
}

}  // namespace

inspection::CameraCalibration DefaultStationCamera(int width, int height) {
  const motion::Cell& cell = SimCell();
  const Eigen::Vector3d centre_W =
      cell.T_W_T * Eigen::AngleAxisd(cell.park[motion::kTurntableAxis], Eigen::Vector3d::UnitZ()) *
      cell.T_T_B.translation();
  // The renderer's look-at camera in a frame with W's axes at the ball's centre. Its up_B is the
  // image's downward direction, so W's −z is: W's z is up in the image.
  render::CameraOptions o;
  o.width = width;
  o.height = height;
  o.view_dir_B = Eigen::Vector3d(1.0, 0.9, 0.7);
  o.up_B = -Eigen::Vector3d::UnitZ();
  const render::Camera cam = render::MakeCamera(o, 110.25);
  return {.width = width,
          .height = height,
          .fx = cam.fx,
          .fy = cam.fy,
          .cx = cam.cx,
          .cy = cam.cy,
          .T_W_C = Eigen::Translation3d(centre_W) * cam.T_C_B.inverse()};
}

SimCamera::SimCamera(std::shared_ptr<grpc::Channel> job_service, SimCameraOptions options)
    : channel_(std::move(job_service)), options_(std::move(options)) {}

SimCamera::~SimCamera() { Stop(); }

void SimCamera::Start() {
  stop_ = false;
  thread_ = std::thread([this] { Run(); });
}

void SimCamera::Stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

absl::Status SimCamera::last_error() const {
  std::lock_guard<std::mutex> l(mu_);
  return last_error_;
}

absl::Status SimCamera::RenderBall(const std::string& truth_path, const std::string& feedback_csv,
                                   const std::string& out_dir, const SimCameraOptions& options) {
  absl::StatusOr<Ball> ball = LoadBall(truth_path);
  if (!ball.ok()) return ball.status();
  return RenderAndWrite(ball->model, ball->T_S_B, nullptr, feedback_csv, out_dir, options);
}

void SimCamera::SetJobService(std::shared_ptr<grpc::Channel> job_service) {
  std::lock_guard<std::mutex> l(mu_);
  channel_ = std::move(job_service);
  ++channel_gen_;
}

std::string SimCamera::FeedbackFromOps(const std::string& job_id) const {
  // ops/<sha256(operation id)>.json = {"operation_id": "<job id>/execute/<version>", ...}
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(options_.motion_data_dir + "/ops", ec)) {
    if (e.path().extension() != ".json") continue;
    absl::StatusOr<std::string> text = ReadFileToString(e.path().string());
    if (!text.ok()) continue;
    const nlohmann::json op = nlohmann::json::parse(*text, nullptr, false);
    if (!op.is_object() ||
        !absl::StartsWith(op.value("operation_id", std::string()), job_id + "/")) {
      continue;
    }
    return op.value("feedback_csv_path", std::string());
  }
  return "";
}

std::shared_ptr<const SimCamera::BeforeView> SimCamera::BeforeFor(const std::string& scan_path) {
  const std::string truth_path = TruthPathForScan(scan_path);
  std::string key;
  if (options_.reuse_before_views) {
    absl::StatusOr<std::string> truth = ReadFileToString(truth_path);
    if (!truth.ok()) return nullptr;
    key = Sha256Hex(*truth);
    if (auto it = by_truth_.find(key); it != by_truth_.end()) {
      ++reused_;
      return it->second;
    }
  }
  absl::StatusOr<Ball> ball = LoadBall(truth_path);
  if (!ball.ok()) return nullptr;
  absl::StatusOr<render::PairOptions> pair_options = PairFor(options_, ball->T_S_B);
  if (!pair_options.ok()) return nullptr;
  absl::StatusOr<render::RenderedView> view = render::RenderBefore(ball->model, *pair_options);
  if (!view.ok()) return nullptr;
  auto b = std::make_shared<const BeforeView>(
      BeforeView{std::move(ball->model), ball->T_S_B, std::move(*view)});
  if (!key.empty()) {
    if (by_truth_.size() >= 32) by_truth_.clear();  // more balls than a soak reuses
    by_truth_[key] = b;
  }
  return b;
}

void SimCamera::Run() {
  std::unique_ptr<v1::JobService::Stub> stub;
  int gen = -1;
  while (!stop_) {
    std::this_thread::sleep_for(std::chrono::duration<double>(options_.poll_s));
    {
      std::lock_guard<std::mutex> l(mu_);
      if (gen != channel_gen_) {
        stub = v1::JobService::NewStub(channel_);
        gen = channel_gen_;
      }
    }
    auto list = [&](v1::JobState state, v1::ListJobsResponse* resp) {
      v1::ListJobsRequest req;
      req.set_state(state);
      req.set_page_size(100);
      grpc::ClientContext ctx;
      ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
      return stub->ListJobs(&ctx, req, resp).ok();  // not while the job service restarts
    };
    // Before views of the balls not inked yet (a handful in flight; more is a stuck cell).
    for (v1::JobState state :
         {v1::JOB_STATE_SCANNED, v1::JOB_STATE_PLANNED, v1::JOB_STATE_EXECUTING}) {
      v1::ListJobsResponse ahead;
      if (!list(state, &ahead)) break;
      for (const v1::Job& j : ahead.jobs()) {
        if (done_.count(j.job_id()) != 0 || before_.count(j.job_id()) != 0) continue;
        if (before_.size() >= 8) before_.clear();
        // Tried once: a ball whose truth or view fails is held as null.
        before_[j.job_id()] = BeforeFor(j.scan_path());
      }
    }
    v1::ListJobsResponse resp;
    if (!list(v1::JOB_STATE_EXECUTED, &resp)) continue;
    for (const v1::Job& j : resp.jobs()) {
      if (done_.count(j.job_id()) != 0) continue;
      std::string feedback = j.feedback_csv_path();
      if (feedback.empty()) {
        if (options_.motion_data_dir.empty()) continue;
        feedback = FeedbackFromOps(j.job_id());  // resolved IN_DOUBT: what really happened
      }
      const std::string out = (std::filesystem::path(options_.dir) / j.ball_id()).string();
      absl::Status s;
      std::shared_ptr<const BeforeView> b;
      if (auto it = before_.find(j.job_id()); it != before_.end()) {
        b = it->second;
      } else if (options_.reuse_before_views) {
        b = BeforeFor(j.scan_path());
      }
      if (b != nullptr) {
        s = RenderAndWrite(b->model, b->T_S_B, &b->view, feedback, out, options_);
      } else {
        s = RenderBall(TruthPathForScan(j.scan_path()), feedback, out, options_);
      }
      if (!s.ok()) {
        std::lock_guard<std::mutex> l(mu_);
        if (last_error_.ok()) {
          last_error_ =
              absl::Status(s.code(), absl::StrCat("camera, ball ", j.ball_id(), ": ", s.message()));
        }
      } else {
        ++rendered_;
      }
      done_.insert(j.job_id());
      before_.erase(j.job_id());
    }
  }
}

}  // namespace inkcell::cell
