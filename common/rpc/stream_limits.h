// Bounds for streaming calls, for every service: a cap on the streams of one method open at
// once, and an idle timeout for client streams.
//
// Each open stream holds something (a temporary file and its descriptor, a thread); without a
// cap, N idle clients hold N of them. A StreamLimiter hands out one StreamSlot per stream and
// refuses more with RESOURCE_EXHAUSTED at once; the slot goes back when the reactor is deleted.
// An IdleWatcher cancels a client stream that has received nothing for idle_timeout_s (the client
// sees CANCELLED; the reactor's OnReadDone(false) cleans up as for any cancelled call).
//
//   rpc::StreamLimiter uploads_{"UploadScan", 8, "--max-upload-streams"};
//   rpc::IdleWatcher idle_{30.0};
//   grpc::ServerReadReactor<Req>* Upload(grpc::CallbackServerContext* ctx, Resp* resp) override {
//     absl::StatusOr<rpc::StreamSlot> slot = uploads_.Acquire();
//     if (!slot.ok()) return rpc::RefuseClientStream<Req>(slot.status());
//     return new UploadReactor(ctx, resp, *std::move(slot), idle_.Watch([ctx] { ctx->TryCancel();
//     }));
//   }
//   // in the reactor: watch_->Touch() on every message received.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/rpc/status.h"
#include "grpcpp/support/server_callback.h"

namespace inkcell::rpc {

/// One open stream's place under a StreamLimiter's cap; released when destroyed. Movable.
class StreamSlot {
 public:
  StreamSlot() = default;
  ~StreamSlot() { Release(); }
  StreamSlot(StreamSlot&& other) noexcept : count_(std::move(other.count_)) {}
  StreamSlot& operator=(StreamSlot&& other) noexcept {
    if (this != &other) {
      Release();
      count_ = std::move(other.count_);
    }
    return *this;
  }
  StreamSlot(const StreamSlot&) = delete;
  StreamSlot& operator=(const StreamSlot&) = delete;

 private:
  friend class StreamLimiter;
  explicit StreamSlot(std::shared_ptr<std::atomic<int>> count) : count_(std::move(count)) {}
  void Release() {
    if (count_ != nullptr) --*count_;
    count_.reset();
  }
  std::shared_ptr<std::atomic<int>> count_;
};

/// At most `max_streams` open streams of one method. Thread-safe; slots may outlive it.
class StreamLimiter {
 public:
  /// `method` and `flag` only name the limit in the refusal ("UploadScan", "--max-upload-streams").
  StreamLimiter(std::string method, int max_streams, std::string flag = "");

  /// A slot, or RESOURCE_EXHAUSTED "<method>: <max> streams open, the limit (<flag>); retry
  /// later" when max_streams are open.
  absl::StatusOr<StreamSlot> Acquire();
  int open() const { return count_->load(); }
  int max_streams() const { return max_; }

 private:
  const std::string method_, flag_;
  const int max_;
  std::shared_ptr<std::atomic<int>> count_ = std::make_shared<std::atomic<int>>(0);
};

/// Watches client streams on one thread of its own and calls a stream's `on_idle` (on that
/// thread, once) when it has not been touched for idle_timeout_s. The check runs every
/// idle_timeout_s / 4 (at most once a second), so a stream is cancelled between 1 and 1.25 ×
/// idle_timeout_s after its last message.
class IdleWatcher {
 public:
  class Handle;

  /// 0.01 ≤ idle_timeout_s (smaller values are raised to it).
  explicit IdleWatcher(double idle_timeout_s);
  /// Stops the thread; outstanding handles stay valid and are simply no longer watched.
  ~IdleWatcher();
  IdleWatcher(const IdleWatcher&) = delete;
  IdleWatcher& operator=(const IdleWatcher&) = delete;

  /// Starts watching one stream; the clock starts now.
  std::unique_ptr<Handle> Watch(std::function<void()> on_idle);
  double idle_timeout_s() const { return timeout_s_; }

 private:
  struct Entry {
    std::recursive_mutex mu;  // held while on_idle runs; recursive: it may end the stream inline
    bool alive = true;
    bool fired = false;
    std::atomic<std::int64_t> last_ns{0};
    std::function<void()> on_idle;
  };
  struct State {
    std::mutex mu;
    std::condition_variable cv;
    bool stopping = false;
    std::uint64_t next_id = 1;
    std::map<std::uint64_t, std::shared_ptr<Entry>> entries;
  };
  static std::int64_t NowNs();
  void Run();

  const double timeout_s_;
  std::shared_ptr<State> state_ = std::make_shared<State>();
  std::thread thread_;

 public:
  /// A watched stream. Touch() on every message received; destroying it stops the watch (after
  /// the destructor returns, on_idle is not running and never will, unless it is the caller).
  class Handle {
   public:
    ~Handle();
    Handle(const Handle&) = delete;
    Handle& operator=(const Handle&) = delete;
    void Touch() { entry_->last_ns = NowNs(); }
    /// True once on_idle was called.
    bool expired() const;

   private:
    friend class IdleWatcher;
    Handle(std::shared_ptr<State> state, std::uint64_t id, std::shared_ptr<Entry> entry)
        : state_(std::move(state)), id_(id), entry_(std::move(entry)) {}
    std::shared_ptr<State> state_;
    std::uint64_t id_;
    std::shared_ptr<Entry> entry_;
  };
};

/// A server-streaming reactor that finishes at once with `status` (a refused stream).
template <typename Response>
grpc::ServerWriteReactor<Response>* RefuseServerStream(const absl::Status& status) {
  class Refused final : public grpc::ServerWriteReactor<Response> {
   public:
    explicit Refused(grpc::Status s) { this->Finish(std::move(s)); }
    void OnDone() override { delete this; }
  };
  return new Refused(ToGrpcStatus(status));
}

/// A client-streaming reactor that finishes at once with `status` (a refused stream).
template <typename Request>
grpc::ServerReadReactor<Request>* RefuseClientStream(const absl::Status& status) {
  class Refused final : public grpc::ServerReadReactor<Request> {
   public:
    explicit Refused(grpc::Status s) { this->Finish(std::move(s)); }
    void OnDone() override { delete this; }
  };
  return new Refused(ToGrpcStatus(status));
}

}  // namespace inkcell::rpc
