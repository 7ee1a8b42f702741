#include "common/rpc/offload_unary.h"

#include <atomic>
#include <chrono>
#include <memory>

#include "absl/strings/str_cat.h"
#include "common/client_text.h"
#include "common/rpc/call_metadata.h"
#include "common/rpc/log.h"
#include "common/rpc/status.h"
#include "common/stopwatch.h"

namespace inkcell::rpc {
namespace {

// One call's way out: logged, then finished, exactly once (the worker's normal end and the
// pool's on_exception path may both reach it).
class CallEnd {
 public:
  CallEnd(grpc::CallbackServerContext* ctx, const UnaryCall& call)
      : reactor_(ctx->DefaultReactor()),
        method_(call.method),
        job_id_(ClientMetadata(*ctx, kJobIdMetadata)),
        ball_id_(ClientText(call.ball_id.empty() ? ClientMetadata(*ctx, kBallIdMetadata)
                                                 : call.ball_id)),
        polled_(call.polled) {}

  grpc::ServerUnaryReactor* reactor() const { return reactor_; }

  void Finish(const absl::Status& s, absl::string_view note = "") {
    if (finished_.exchange(true)) return;
    const LogLevel level = !s.ok()   ? LogLevel::kWarning
                           : polled_ ? LogLevel::kDebug
                                     : LogLevel::kInfo;
    Log(level, s.ok() ? "call done" : "call failed",
        {.method = method_,
         .job_id = job_id_,
         .ball_id = ball_id_,
         .code = absl::StatusCodeToString(s.code()),
         .ms = MillisecondsSince(t0_),
         .detail = s.ok() ? note : s.message()});
    reactor_->Finish(ToGrpcStatus(s));
  }

 private:
  grpc::ServerUnaryReactor* const reactor_;
  const std::string method_, job_id_, ball_id_;
  const bool polled_;
  const Clock::time_point t0_ = Clock::now();
  std::atomic<bool> finished_{false};
};

// DEADLINE_EXCEEDED / CANCELLED when the call has ended on the client's side, else OK. The
// deadline first: gRPC cancels a call past its deadline on the server side too.
absl::Status CallEnded(const grpc::CallbackServerContext& ctx, absl::string_view when) {
  if (std::chrono::system_clock::now() >= ctx.deadline()) {
    return absl::DeadlineExceededError(absl::StrCat("deadline passed ", when));
  }
  if (ctx.IsCancelled())
    return absl::CancelledError(absl::StrCat("cancelled by the client ", when));
  return absl::OkStatus();
}

}  // namespace

grpc::ServerUnaryReactor* OffloadUnary(grpc::CallbackServerContext* ctx, WorkerPool& pool,
                                       UnaryCall call, UnaryWork work) {
  auto end = std::make_shared<CallEnd>(ctx, call);
  absl::Status queued = pool.Submit(
      [ctx, end, work = std::move(work)] {
        if (absl::Status s = CallEnded(*ctx, "before the work started"); !s.ok()) {
          return end->Finish(s);
        }
        std::string note;
        absl::Status s = work(&note);
        if (absl::Status cut = CallEnded(*ctx, "while the work ran; its result is dropped");
            !cut.ok()) {
          s = cut;
        }
        end->Finish(s, note);  // last: a throw before it leaves the call to on_exception
      },
      [end](const absl::Status& s) { end->Finish(s); });
  if (!queued.ok()) end->Finish(queued);  // RESOURCE_EXHAUSTED, or UNAVAILABLE at shutdown
  return end->reactor();
}

grpc::ServerUnaryReactor* OffloadUnary(grpc::CallbackServerContext* ctx, WorkerPool& pool,
                                       UnaryCall call, std::function<absl::Status()> work) {
  return OffloadUnary(ctx, pool, std::move(call),
                      UnaryWork([work = std::move(work)](std::string*) { return work(); }));
}

grpc::ServerUnaryReactor* RefuseUnary(grpc::CallbackServerContext* ctx, const UnaryCall& call,
                                      const absl::Status& status) {
  CallEnd end(ctx, call);
  end.Finish(status);
  return end.reactor();
}

}  // namespace inkcell::rpc
