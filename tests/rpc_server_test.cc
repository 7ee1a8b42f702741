// The shared rpc bootstrap over real gRPC on loopback (port 0): a worker pool whose every worker
// is stuck turns health NOT_SERVING (and back), a task that throws ends its call with INTERNAL
// and the server keeps serving, and shutdown returns although a call is stuck in the pool for
// good. A stand-in ScanService whose ProcessScan blocks until the test releases it plays the
// stuck call (a FIFO opened by a real handler blocks the same way).
#include <atomic>
#include <chrono>
#include <future>
#include <memory>
#include <stdexcept>
#include <thread>

#include "common/rpc/client.h"
#include "common/rpc/server.h"
#include "common/rpc/status.h"
#include "grpcpp/grpcpp.h"
#include "gtest/gtest.h"
#include "inkcell/v1/scan.grpc.pb.h"

namespace inkcell::rpc {
namespace {

// ProcessScan: scan_id "block" waits for the gate on a pool worker, "throw" throws there,
// anything else answers NOT_FOUND from the worker.
class GatedScanService final : public v1::ScanService::CallbackService {
 public:
  GatedScanService(WorkerPool* pool, std::shared_future<void> gate, std::atomic<int>* blocked)
      : pool_(pool), gate_(std::move(gate)), blocked_(blocked) {}

  grpc::ServerUnaryReactor* ProcessScan(grpc::CallbackServerContext* ctx,
                                        const v1::ProcessScanRequest* req,
                                        v1::ProcessScanResponse*) override {
    grpc::ServerUnaryReactor* reactor = ctx->DefaultReactor();
    auto finish = [reactor](const absl::Status& s) { reactor->Finish(ToGrpcStatus(s)); };
    const std::string id = req->scan_id();
    absl::Status q = pool_->Submit(
        [this, id, finish] {
          if (id == "throw") throw std::runtime_error("weakly_canonical: File name too long");
          if (id == "block") {
            ++*blocked_;
            gate_.wait();
          }
          finish(absl::NotFoundError("no such scan"));
        },
        finish);
    if (!q.ok()) finish(q);
    return reactor;
  }

 private:
  WorkerPool* pool_;
  std::shared_future<void> gate_;
  std::atomic<int>* blocked_;
};

struct TestServer {
  // Shared with the service: a stuck handler may outlive the test's scope once abandoned.
  std::shared_ptr<std::promise<void>> release = std::make_shared<std::promise<void>>();
  std::shared_future<void> gate = release->get_future().share();
  std::shared_ptr<std::atomic<int>> blocked = std::make_shared<std::atomic<int>>(0);
  std::unique_ptr<Server> server;
};

std::unique_ptr<TestServer> Start(ServerOptions o) {
  auto t = std::make_unique<TestServer>();
  auto server = Server::Create(o, "inkcell-rpc-test");
  EXPECT_TRUE(server.ok()) << server.status();
  if (!server.ok()) return nullptr;
  t->server = *std::move(server);
  t->server->AddService(
      std::make_unique<GatedScanService>(&t->server->pool(), t->gate, t->blocked.get()),
      "inkcell.v1.ScanService", {});
  EXPECT_TRUE(t->server->Start().ok());
  return t;
}

std::shared_ptr<grpc::Channel> Channel(const Server& s) {
  return grpc::CreateChannel(absl::StrCat("127.0.0.1:", s.port()),
                             grpc::InsecureChannelCredentials());
}

// Starts ProcessScan(scan_id) on its own thread; the future holds its status.
std::future<grpc::Status> CallAsync(std::shared_ptr<grpc::Channel> ch, std::string scan_id,
                                    int deadline_s) {
  return std::async(std::launch::async, [ch, scan_id, deadline_s] {
    auto stub = v1::ScanService::NewStub(ch);
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(deadline_s));
    v1::ProcessScanRequest req;
    req.set_scan_id(scan_id);
    v1::ProcessScanResponse resp;
    return stub->ProcessScan(&ctx, req, &resp);
  });
}

// Polls health until it is `want` (at most `limit`; health is checked, never a duration).
bool HealthBecomes(const std::shared_ptr<grpc::Channel>& ch, const std::string& service, bool want,
                   std::chrono::seconds limit = std::chrono::seconds(60)) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    absl::StatusOr<bool> up = CheckHealth(ch, service, 5);
    if (up.ok() && *up == want) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

ServerOptions Options() {
  ServerOptions o;
  o.listen = "127.0.0.1:0";
  o.pool = {.threads = 1, .queue_capacity = 2, .stuck_after_s = 0.2};
  o.shutdown_deadline_s = 0.5;
  o.shutdown_grace_s = 0.5;
  return o;
}

TEST(RpcServerTest, HealthIsNotServingWhileEveryWorkerIsStuckAndServingAgainAfter) {
  std::unique_ptr<TestServer> t = Start(Options());
  ASSERT_NE(t, nullptr);
  auto ch = Channel(*t->server);
  ASSERT_TRUE(HealthBecomes(ch, "", true));
  std::future<grpc::Status> stuck = CallAsync(ch, "block", 120);
  while (t->blocked->load() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  // The only worker is blocked past --stuck-after: the server says so.
  EXPECT_TRUE(HealthBecomes(ch, "", false));
  EXPECT_TRUE(HealthBecomes(ch, "inkcell.v1.ScanService", false));
  EXPECT_TRUE(t->server->pool_stuck());
  t->release->set_value();
  EXPECT_EQ(stuck.get().error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_TRUE(HealthBecomes(ch, "", true));
  EXPECT_TRUE(HealthBecomes(ch, "inkcell.v1.ScanService", true));
}

TEST(RpcServerTest, ThrowingHandlerEndsItsCallWithInternalAndTheServerLivesOn) {
  std::unique_ptr<TestServer> t = Start(Options());
  ASSERT_NE(t, nullptr);
  auto ch = Channel(*t->server);
  const grpc::Status s = CallAsync(ch, "throw", 30).get();
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INTERNAL) << s.error_message();
  EXPECT_EQ(s.error_message().find("File name too long"), std::string::npos) << s.error_message();
  EXPECT_EQ(CallAsync(ch, "other", 30).get().error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(t->server->pool().exceptions(), 1u);
  t->release->set_value();
}

TEST(RpcServerTest, ShutdownReturnsAlthoughACallIsStuckInThePool) {
  std::unique_ptr<TestServer> t = Start(Options());
  ASSERT_NE(t, nullptr);
  auto ch = Channel(*t->server);
  std::future<grpc::Status> stuck = CallAsync(ch, "block", 120);
  while (t->blocked->load() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  // Runs on a thread of its own so that a hang fails the test instead of blocking it forever.
  auto shutdown = std::async(std::launch::async, [&] { t->server->Shutdown(); });
  ASSERT_EQ(shutdown.wait_for(std::chrono::seconds(60)), std::future_status::ready)
      << "Shutdown did not return with a call stuck in the pool";
  EXPECT_TRUE(t->server->abandoned());
  // The client does not wait for the abandoned call.
  EXPECT_NE(stuck.get().error_code(), grpc::StatusCode::OK);
  // The abandoned handler is released; the server object (leaked by design) stays valid for it.
  (void)t->server.release();
  t->release->set_value();
}

}  // namespace
}  // namespace inkcell::rpc
