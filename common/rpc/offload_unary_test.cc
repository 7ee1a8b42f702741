// rpc::OffloadUnary over real gRPC on loopback (port 0), with a stand-in ScanService whose
// ProcessScan is offloaded: a call whose deadline passes in the queue is DEADLINE_EXCEEDED and
// its work never runs; a client's cancel is CANCELLED (in the queue: the work never runs; while
// it runs: its result is dropped); a full pool is RESOURCE_EXHAUSTED; work that throws is
// INTERNAL and the server serves on. The server's log line says the same code as the client.
#include "common/rpc/offload_unary.h"

#include <atomic>
#include <chrono>
#include <future>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/rpc/log.h"
#include "common/rpc/server.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "inkcell/v1/scan.grpc.pb.h"

namespace inkcell::rpc {
namespace {

using std::chrono::milliseconds;

// What the stand-in's work saw. Shared: a worker may still hold it after a test's end.
struct Probe {
  std::promise<void> release;
  std::shared_future<void> gate = release.get_future().share();
  std::atomic<int> ran{0};      // work bodies started
  std::atomic<int> entered{0};  // "block" bodies waiting at the gate
};

// ProcessScan: scan_id "block" waits for the gate, "until-cancelled" until the server sees the
// client's cancel (as long work would go on meanwhile), "throw" throws, "" is refused before the
// pool, anything else answers OK.
class StandInService final : public v1::ScanService::CallbackService {
 public:
  StandInService(WorkerPool* pool, std::shared_ptr<Probe> probe)
      : pool_(pool), probe_(std::move(probe)) {}

  grpc::ServerUnaryReactor* ProcessScan(grpc::CallbackServerContext* ctx,
                                        const v1::ProcessScanRequest* req,
                                        v1::ProcessScanResponse* resp) override {
    const UnaryCall call{.method = "ProcessScan", .ball_id = req->ball_id()};
    if (req->scan_id().empty()) {
      return RefuseUnary(ctx, call, absl::InvalidArgumentError("scan_id: empty"));
    }
    return OffloadUnary(
        ctx, *pool_, call, [probe = probe_, ctx, req, resp](std::string* note) -> absl::Status {
          ++probe->ran;
          if (req->scan_id() == "throw") throw std::runtime_error("boom");
          if (req->scan_id() == "block") {
            ++probe->entered;
            probe->gate.wait();
          }
          if (req->scan_id() == "until-cancelled") {
            ++probe->entered;
            const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(10);
            while (!ctx->IsCancelled() && std::chrono::steady_clock::now() < end) {
              std::this_thread::sleep_for(milliseconds(1));
            }
          }
          resp->set_scan_result_id("result");
          *note = "result";
          return absl::OkStatus();
        });
  }

 private:
  WorkerPool* pool_;
  std::shared_ptr<Probe> probe_;
};

// Captures the log lines of the process while it lives, in the JSON format (its fields are
// what the tests check; the text format's words are checked in rpc_test).
class LogCapture {
 public:
  LogCapture() {
    SetLogFormat(LogFormat::kJson);
    SetLogSink([this](absl::string_view line) {
      std::lock_guard<std::mutex> lock(mu_);
      lines_.emplace_back(line);
    });
  }
  ~LogCapture() {
    SetLogSink(nullptr);
    SetLogFormat(LogFormat::kText);
  }

  // Waits (bounded) for a line holding every one of `parts`.
  bool Has(const std::vector<std::string>& parts) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (std::chrono::steady_clock::now() < end) {
      {
        std::lock_guard<std::mutex> lock(mu_);
        for (const std::string& l : lines_) {
          bool all = true;
          for (const std::string& p : parts) all = all && absl::StrContains(l, p);
          if (all) return true;
        }
      }
      std::this_thread::sleep_for(milliseconds(5));
    }
    return false;
  }
  std::string All() {
    std::lock_guard<std::mutex> lock(mu_);
    std::string out;
    for (const std::string& l : lines_) out += l;
    return out;
  }

 private:
  std::mutex mu_;
  std::vector<std::string> lines_;
};

class OffloadUnaryTest : public ::testing::Test {
 protected:
  void StartServer(int threads, int queue_capacity) {
    ServerOptions o;
    o.listen = "127.0.0.1:0";
    o.pool = {.threads = threads, .queue_capacity = queue_capacity};
    o.shutdown_deadline_s = 0.5;
    o.shutdown_grace_s = 0.5;
    auto server = Server::Create(o, "inkcell-offload-test");
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
    server_->AddService(std::make_unique<StandInService>(&server_->pool(), probe_),
                        "inkcell.v1.ScanService", {});
    ASSERT_TRUE(server_->Start().ok());
    stub_ = v1::ScanService::NewStub(grpc::CreateChannel(
        absl::StrCat("127.0.0.1:", server_->port()), grpc::InsecureChannelCredentials()));
  }

  void TearDown() override {
    Release();
    if (server_ != nullptr) server_->Shutdown();
  }

  // Holds the only worker with a task of the test's own until Release().
  void OccupyWorker() {
    ASSERT_TRUE(server_->pool().Submit([gate = probe_->gate] { gate.wait(); }).ok());
    ASSERT_TRUE(WaitFor([&] { return server_->pool().running() == 1; }));
  }
  void Release() {
    if (!released_) probe_->release.set_value();
    released_ = true;
  }
  bool Drained() {
    return WaitFor([&] { return server_->pool().running() + server_->pool().queued() == 0; });
  }

  template <typename Pred>
  static bool WaitFor(Pred pred) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (!pred()) {
      if (std::chrono::steady_clock::now() > end) return false;
      std::this_thread::sleep_for(milliseconds(1));
    }
    return true;
  }

  grpc::Status Call(const std::string& scan_id, grpc::ClientContext* ctx) {
    v1::ProcessScanRequest req;
    req.set_scan_id(scan_id);
    req.set_ball_id("ball-7");
    v1::ProcessScanResponse resp;
    return stub_->ProcessScan(ctx, req, &resp);
  }
  grpc::Status Call(const std::string& scan_id) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    return Call(scan_id, &ctx);
  }

  LogCapture log_;
  std::shared_ptr<Probe> probe_ = std::make_shared<Probe>();
  bool released_ = false;
  std::unique_ptr<Server> server_;
  std::unique_ptr<v1::ScanService::Stub> stub_;
};

TEST_F(OffloadUnaryTest, AnsweredCallIsLoggedWithMethodBallCodeAndDuration) {
  StartServer(1, 1);
  const grpc::Status s = Call("plain");
  EXPECT_TRUE(s.ok()) << s.error_message();
  EXPECT_TRUE(log_.Has({"\"method\":\"ProcessScan\"", "\"ball_id\":\"ball-7\"", "\"code\":\"OK\"",
                        "\"ms\":", "\"msg\":\"call done\"", "\"detail\":\"result\""}));
}

TEST_F(OffloadUnaryTest, DeadlinePassedInTheQueueIsDeadlineExceededAndTheWorkNeverRuns) {
  StartServer(1, 1);
  OccupyWorker();
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + milliseconds(200));
  const grpc::Status s = Call("plain", &ctx);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::DEADLINE_EXCEEDED) << s.error_message();
  // The server's deadline is the client's plus the request's transit (the timeout travels as a
  // duration): give it a margin past that before the queued task may start.
  std::this_thread::sleep_for(milliseconds(300));
  Release();
  ASSERT_TRUE(Drained());
  EXPECT_EQ(probe_->ran.load(), 0);
  EXPECT_TRUE(log_.Has({"\"code\":\"DEADLINE_EXCEEDED\"", "before the work started"}))
      << log_.All();
}

TEST_F(OffloadUnaryTest, CancelInTheQueueIsCancelledAndTheWorkNeverRuns) {
  StartServer(1, 1);
  OccupyWorker();
  grpc::ClientContext ctx;
  std::future<grpc::Status> call =
      std::async(std::launch::async, [&] { return Call("plain", &ctx); });
  ASSERT_TRUE(WaitFor([&] { return server_->pool().queued() == 1; }));
  ctx.TryCancel();
  const grpc::Status s = call.get();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::CANCELLED) << s.error_message();
  // The server learns of the cancel (an HTTP/2 RST_STREAM) a moment after the client.
  std::this_thread::sleep_for(milliseconds(300));
  Release();
  ASSERT_TRUE(Drained());
  EXPECT_EQ(probe_->ran.load(), 0);
  EXPECT_TRUE(log_.Has({"\"code\":\"CANCELLED\"", "before the work started"})) << log_.All();
}

TEST_F(OffloadUnaryTest, CancelWhileTheWorkRunsIsCancelled) {
  StartServer(1, 1);
  grpc::ClientContext ctx;
  std::future<grpc::Status> call =
      std::async(std::launch::async, [&] { return Call("until-cancelled", &ctx); });
  ASSERT_TRUE(WaitFor([&] { return probe_->entered.load() == 1; }));
  ctx.TryCancel();
  const grpc::Status s = call.get();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::CANCELLED) << s.error_message();
  ASSERT_TRUE(Drained());
  EXPECT_EQ(probe_->ran.load(), 1);
  // The work answered OK, but the client had gone: the log says what the client saw.
  EXPECT_TRUE(log_.Has({"\"code\":\"CANCELLED\"", "while the work ran"})) << log_.All();
}

TEST_F(OffloadUnaryTest, FullPoolIsResourceExhaustedAndTheWorkNeverRuns) {
  StartServer(1, 0);
  OccupyWorker();
  const grpc::Status s = Call("plain");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
  EXPECT_TRUE(log_.Has({"\"code\":\"RESOURCE_EXHAUSTED\"", "\"method\":\"ProcessScan\""}));
  Release();
  ASSERT_TRUE(Drained());
  EXPECT_EQ(probe_->ran.load(), 0);
  // Once the worker is free the same call gets through.
  EXPECT_TRUE(Call("plain").ok());
}

TEST_F(OffloadUnaryTest, WorkThatThrowsIsInternalAndTheServerServesOn) {
  StartServer(1, 1);
  const grpc::Status s = Call("throw");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INTERNAL) << s.error_message();
  // The message does not quote the exception (it may carry paths or client input).
  EXPECT_FALSE(absl::StrContains(s.error_message(), "boom")) << s.error_message();
  EXPECT_TRUE(log_.Has({"\"code\":\"INTERNAL\"", "\"method\":\"ProcessScan\""}));
  EXPECT_EQ(server_->pool().exceptions(), 1u);
  const grpc::Status after = Call("plain");
  EXPECT_TRUE(after.ok()) << after.error_message();
}

TEST_F(OffloadUnaryTest, RefusedRequestIsLoggedAlikeAndNothingRuns) {
  StartServer(1, 1);
  const grpc::Status s = Call("");
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << s.error_message();
  EXPECT_TRUE(log_.Has({"\"code\":\"INVALID_ARGUMENT\"", "\"msg\":\"call failed\"",
                        "\"detail\":\"scan_id: empty\""}));
  EXPECT_EQ(probe_->ran.load(), 0);
}

}  // namespace
}  // namespace inkcell::rpc
