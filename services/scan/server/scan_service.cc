#include "services/scan/server/scan_service.h"

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "common/client_text.h"
#include "common/rpc/call_metadata.h"
#include "common/rpc/log.h"
#include "common/rpc/offload_unary.h"
#include "common/rpc/status.h"
#include "common/rpc/stream_limits.h"
#include "common/status_macros.h"
#include "common/stopwatch.h"
#include "inkcell/v1/scan.grpc.pb.h"

namespace inkcell::scan_server {
namespace {

using rpc::Log;
using rpc::LogLevel;

void LogCall(absl::string_view method, absl::string_view job_id, absl::string_view ball_id,
             const absl::Status& s, Clock::time_point t0, absl::string_view detail) {
  Log(s.ok() ? LogLevel::kInfo : LogLevel::kWarning, s.ok() ? "call done" : "call failed",
      {.method = method,
       .job_id = job_id,
       .ball_id = ball_id,
       .code = absl::StatusCodeToString(s.code()),
       .ms = MillisecondsSince(t0),
       .detail = s.ok() ? detail : s.message()});
}

absl::StatusOr<scan::Units> UnitsFromProto(v1::Units u, absl::string_view field) {
  switch (u) {
    case v1::UNITS_MILLIMETRES:
      return scan::Units::kMillimetres;
    case v1::UNITS_METRES:
      return scan::Units::kMetres;
    case v1::UNITS_AUTO:
      return scan::Units::kAuto;
    case v1::UNITS_UNSPECIFIED:
      return absl::InvalidArgumentError(absl::StrCat(
          field, ": UNITS_UNSPECIFIED; say UNITS_MILLIMETRES, UNITS_METRES or UNITS_AUTO"));
    default:
      return absl::InvalidArgumentError(
          absl::StrCat(field, ": ", static_cast<int>(u),
                       " is not a Units value; say UNITS_MILLIMETRES, UNITS_METRES or UNITS_AUTO"));
  }
}

v1::Units UnitsToProto(absl::string_view name) {
  if (name == "m") return v1::UNITS_METRES;
  if (name == "mm") return v1::UNITS_MILLIMETRES;
  return v1::UNITS_UNSPECIFIED;
}

// ProcessScanResponse from the stored scan.json (so a first call and its repeats answer alike).
absl::Status FillResponse(const ProcessOutcome& out, v1::ProcessScanResponse* resp) {
  const nlohmann::json& j = out.scan;
  try {
    resp->set_scan_result_id(out.scan_result_id);
    const nlohmann::json& s = j.at("sphere");
    v1::Sphere* sphere = resp->mutable_sphere();
    sphere->mutable_center_mm()->set_x(s.at("center").at(0).get<double>());
    sphere->mutable_center_mm()->set_y(s.at("center").at(1).get<double>());
    sphere->mutable_center_mm()->set_z(s.at("center").at(2).get<double>());
    sphere->set_radius_mm(s.at("radius").get<double>());
    sphere->set_rms_mm(s.value("rms_residual_mm", 0.0));
    const nlohmann::json& c = j.at("counts");
    sphere->set_inliers(c.value("sphere_inliers", std::uint64_t{0}));
    for (const auto& row : j.at("T_S_B")) {
      for (const auto& v : row) resp->mutable_t_s_b()->add_m(v.get<double>());
    }
    resp->set_units_used(UnitsToProto(j.value("units_detected", "")));
    resp->set_input_points(c.value("input", std::uint64_t{0}));
    resp->set_cleaned_points(c.value("after_outliers", std::uint64_t{0}));
    resp->set_groove_points(j.value("groove_B_points", std::uint64_t{0}));
    resp->set_groove_cloud_path(out.dir + "/groove_B.ply");
    for (const auto& [name, value] : j.at("timings_ms").items()) {
      if (!value.is_number()) continue;
      v1::Metric* m = resp->add_metrics();
      m->set_name(absl::StrCat(name, "_ms"));
      m->set_value(value.get<double>());
    }
    v1::Metric* reused = resp->add_metrics();
    reused->set_name("reused");
    reused->set_value(out.reused ? 1 : 0);
  } catch (const nlohmann::json::exception& e) {
    return absl::DataLossError(
        absl::StrCat("stored scan.json of ", out.scan_result_id, ": ", e.what()));
  }
  return absl::OkStatus();
}

// One UploadScan stream. Each reaction does bounded work (one ≤ 2 MiB message: hash and append
// to the page cache), so the reactor threads are never held for long.
// The stream holds a slot of the service's UploadScan cap and is watched for idleness: silent for
// uploads.idle_timeout_s, it is cancelled and ends here through OnReadDone(false).
class UploadReactor final : public grpc::ServerReadReactor<v1::UploadScanRequest> {
 public:
  UploadReactor(const ScanStoreOptions& options, const ScanUploadOptions& uploads,
                grpc::CallbackServerContext* ctx, v1::UploadScanResponse* resp,
                rpc::StreamSlot slot, rpc::IdleWatcher* idle)
      : options_(options),
        uploads_(uploads),
        ctx_(ctx),
        resp_(resp),
        job_id_(rpc::ClientMetadata(*ctx, rpc::kJobIdMetadata)),
        slot_(std::move(slot)),
        idle_(idle->Watch([ctx] { ctx->TryCancel(); })) {
    // Tells the client now, not at the end, that the stream holds a slot under the cap.
    ctx->AddInitialMetadata(rpc::kStreamAdmittedMetadata, "admitted");
    StartSendInitialMetadata();
    StartRead(&req_);
  }

  void OnReadDone(bool ok) override {
    idle_->Touch();
    if (!ok) {  // the client closed its side, or the call was cancelled
      if (idle_->expired()) {
        return Done(absl::DeadlineExceededError(
            absl::StrCat("upload idle for more than ", uploads_.idle_timeout_s,
                         " s; the stream was cancelled and its data discarded")));
      }
      if (ctx_->IsCancelled()) return Done(absl::CancelledError("upload cancelled"));
      if (writer_ == nullptr) {
        return Done(absl::InvalidArgumentError(
            "header: the stream ended without a ScanHeader (the first UploadScanRequest must "
            "set header)"));
      }
      absl::StatusOr<UploadInfo> info = writer_->Commit();
      if (!info.ok()) return Done(info.status());
      resp_->set_scan_id(info->scan_id);
      resp_->set_points(info->point_count);
      resp_->set_bytes(info->total_bytes);
      return Done(absl::OkStatus());
    }
    absl::Status s = Handle();
    if (!s.ok()) return Done(s);
    StartRead(&req_);
  }

  void OnDone() override { delete this; }

 private:
  absl::Status Handle() {
    switch (req_.part_case()) {
      case v1::UploadScanRequest::kHeader: {
        if (writer_ != nullptr) {
          return absl::InvalidArgumentError("header: sent twice; only the first message is one");
        }
        const v1::ScanHeader& h = req_.header();
        UploadInfo info;
        info.scan_id = h.scan_id();
        info.ball_id = h.ball_id();
        info.point_count = h.point_count();
        info.total_bytes = h.total_bytes();
        info.sha256_hex = h.sha256_hex();
        ball_id_ = ClientText(h.ball_id());
        if (h.total_bytes() > uploads_.max_upload_bytes) {
          return absl::ResourceExhaustedError(absl::StrCat(
              "header.total_bytes: ", h.total_bytes(), " bytes exceed this server's limit of ",
              uploads_.max_upload_bytes, " bytes for an upload (--max-upload-bytes)"));
        }
        switch (h.layout()) {
          case v1::CLOUD_LAYOUT_XYZ_F32_LE:
            info.layout = UploadLayout::kXyzF32Le;
            break;
          case v1::CLOUD_LAYOUT_FILE:
            info.layout = UploadLayout::kFile;
            break;
          default:
            return absl::InvalidArgumentError(
                absl::StrCat("header.layout: ", v1::CloudLayout_Name(h.layout()),
                             "; say CLOUD_LAYOUT_XYZ_F32_LE or CLOUD_LAYOUT_FILE"));
        }
        INKCELL_ASSIGN_OR_RETURN(info.units, UnitsFromProto(h.units(), "header.units"));
        INKCELL_ASSIGN_OR_RETURN(writer_, UploadWriter::Begin(options_, std::move(info)));
        return absl::OkStatus();
      }
      case v1::UploadScanRequest::kChunk: {
        if (writer_ == nullptr) {
          return absl::InvalidArgumentError(
              "header: the first UploadScanRequest must be a ScanHeader; got a chunk");
        }
        if (req_.chunk().size() > kMaxChunkBytes) {
          return absl::InvalidArgumentError(absl::StrCat("chunk: ", req_.chunk().size(),
                                                         " bytes; chunks are at most ",
                                                         kMaxChunkBytes, " (1 MiB)"));
        }
        absl::Status s = writer_->Append(req_.chunk());
        req_.clear_chunk();
        return s;
      }
      default:
        return absl::InvalidArgumentError("part: empty UploadScanRequest; set header or chunk");
    }
  }

  void Done(const absl::Status& s) {
    LogCall("UploadScan", job_id_, ball_id_, s, t0_,
            writer_
                ? absl::StrCat(writer_->info().scan_id, ": ", writer_->received_bytes(), " bytes")
                : "");
    writer_.reset();  // an unfinished upload's temporary file goes now
    Finish(rpc::ToGrpcStatus(s));
  }

  const ScanStoreOptions& options_;
  const ScanUploadOptions& uploads_;
  grpc::CallbackServerContext* ctx_;
  v1::UploadScanResponse* resp_;
  v1::UploadScanRequest req_;
  std::unique_ptr<UploadWriter> writer_;
  const std::string job_id_;
  std::string ball_id_;
  const Clock::time_point t0_ = Clock::now();
  rpc::StreamSlot slot_;                            // freed when the reactor goes
  std::unique_ptr<rpc::IdleWatcher::Handle> idle_;  // ditto: never fires after that
};

class ScanServiceImpl final : public v1::ScanService::CallbackService {
 public:
  ScanServiceImpl(ScanStoreOptions options, rpc::WorkerPool* pool, ScanUploadOptions uploads)
      : options_(std::move(options)),
        pool_(pool),
        uploads_(uploads),
        upload_streams_("UploadScan", uploads.max_streams, "--max-upload-streams"),
        idle_(uploads.idle_timeout_s) {}

  grpc::ServerReadReactor<v1::UploadScanRequest>* UploadScan(
      grpc::CallbackServerContext* ctx, v1::UploadScanResponse* resp) override {
    absl::StatusOr<rpc::StreamSlot> slot = upload_streams_.Acquire();
    if (!slot.ok()) {
      LogCall("UploadScan", rpc::ClientMetadata(*ctx, rpc::kJobIdMetadata), "", slot.status(),
              Clock::now(), "");
      return rpc::RefuseClientStream<v1::UploadScanRequest>(slot.status());
    }
    return new UploadReactor(options_, uploads_, ctx, resp, *std::move(slot), &idle_);
  }

  grpc::ServerUnaryReactor* ProcessScan(grpc::CallbackServerContext* ctx,
                                        const v1::ProcessScanRequest* req,
                                        v1::ProcessScanResponse* resp) override {
    const rpc::UnaryCall call{.method = "ProcessScan", .ball_id = req->ball_id()};
    absl::StatusOr<ProcessRequest> pr = Translate(*req);
    if (!pr.ok()) return rpc::RefuseUnary(ctx, call, pr.status());
    return rpc::OffloadUnary(
        ctx, *pool_, call, [this, resp, pr = *std::move(pr)](std::string* note) -> absl::Status {
          absl::StatusOr<ProcessOutcome> out = scan_server::ProcessScan(options_, pr);
          if (!out.ok()) return out.status();
          *note = absl::StrCat(out->scan_result_id, out->reused ? " (stored)" : " (computed)");
          return FillResponse(*out, resp);
        });
  }

 private:
  static absl::StatusOr<ProcessRequest> Translate(const v1::ProcessScanRequest& req) {
    ProcessRequest pr;
    pr.recipe = req.recipe();
    switch (req.source_case()) {
      case v1::ProcessScanRequest::kScanId:
        if (req.scan_id().empty()) return absl::InvalidArgumentError("scan_id: empty");
        pr.scan_id = req.scan_id();
        break;
      case v1::ProcessScanRequest::kFilePath:
        if (req.file_path().empty()) return absl::InvalidArgumentError("file_path: empty");
        pr.file_path = req.file_path();
        break;
      default:
        return absl::InvalidArgumentError("source: set scan_id (an upload) or file_path");
    }
    if (req.units() != v1::UNITS_UNSPECIFIED) {
      INKCELL_ASSIGN_OR_RETURN(pr.units, UnitsFromProto(req.units(), "units"));
    } else if (!pr.file_path.empty()) {
      return absl::InvalidArgumentError(
          "units: UNITS_UNSPECIFIED; say UNITS_MILLIMETRES, UNITS_METRES or UNITS_AUTO (required "
          "for file_path sources)");
    }
    return pr;
  }

  const ScanStoreOptions options_;
  rpc::WorkerPool* pool_;
  const ScanUploadOptions uploads_;
  rpc::StreamLimiter upload_streams_;
  rpc::IdleWatcher idle_;
};

}  // namespace

rpc::MethodRoles ScanServiceRoles() {
  using rpc::Role;
  return {{"/inkcell.v1.ScanService/UploadScan", {Role::kOperator, Role::kAdmin}},
          {"/inkcell.v1.ScanService/ProcessScan", {Role::kOperator, Role::kAdmin}}};
}

absl::Status ScanUploadOptions::Validate() const {
  if (max_streams < 1 || max_streams > 1024) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max-upload-streams: ", max_streams, "; must be 1..1024"));
  }
  if (!(idle_timeout_s >= 0.1 && idle_timeout_s <= 3600)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--upload-idle-timeout: ", idle_timeout_s, " s; must be 0.1..3600"));
  }
  if (max_upload_bytes < 1) return absl::InvalidArgumentError("--max-upload-bytes: must be ≥ 1");
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<grpc::Service>> MakeScanService(const ScanStoreOptions& options,
                                                               rpc::WorkerPool* pool,
                                                               const ScanUploadOptions& uploads) {
  INKCELL_RETURN_IF_ERROR(uploads.Validate());
  ScanStoreOptions o = options;
  std::error_code ec;
  if (!o.data_dir.empty()) o.data_dir = std::filesystem::absolute(o.data_dir, ec).string();
  INKCELL_RETURN_IF_ERROR(PrepareDataDir(o));
  return std::unique_ptr<grpc::Service>(new ScanServiceImpl(std::move(o), pool, uploads));
}

}  // namespace inkcell::scan_server
