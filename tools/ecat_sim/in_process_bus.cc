#include "tools/ecat_sim/in_process_bus.h"

#include <time.h>

#include <algorithm>
#include <deque>
#include <vector>

#include "common/random.h"
#include "services/motion/ethercat/frame.h"

namespace inkcell::ecat_sim {

namespace {

std::int64_t NowNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return std::int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

void SleepUntil(std::int64_t t_ns) {
  timespec ts{};
  ts.tv_sec = t_ns / 1'000'000'000;
  ts.tv_nsec = t_ns % 1'000'000'000;
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) != 0) {
  }
}

class SyncTransport final : public ethercat::FrameTransport {
 public:
  SyncTransport(SlaveChain& chain, double drop_rate, std::uint64_t seed,
                std::int64_t max_clock_step_ns)
      : chain_(chain), drop_rate_(drop_rate), rng_(seed, 17), max_step_ns_(max_clock_step_ns) {}

  absl::Status Send(std::span<const std::uint8_t> bytes) override {
    ++sent_;
    if (drop_rate_ > 0 && rng_.Uniform() < drop_rate_) return absl::OkStatus();
    if (!ethercat::DecodeFrameInto(bytes, frame_).ok()) return absl::OkStatus();  // as a wire
    const std::int64_t now = NowNs();
    chain_.ProcessFrame(frame_, SimClock(now));
    Reply r;
    if (!spare_.empty()) {
      r.bytes = std::move(spare_.back());
      spare_.pop_back();
    }
    r.ready_ns = now + std::int64_t{chain_.reply_delay_ms()} * 1'000'000;
    if (ethercat::EncodeFrameInto(frame_, r.bytes).ok()) replies_.push_back(std::move(r));
    return absl::OkStatus();
  }

  absl::StatusOr<std::size_t> Receive(std::span<std::uint8_t> buffer,
                                      absl::Duration timeout) override {
    const std::int64_t deadline = NowNs() + absl::ToInt64Nanoseconds(timeout);
    if (replies_.empty() || replies_.front().ready_ns > deadline) {
      SleepUntil(deadline);
      return absl::DeadlineExceededError("in-process simulator: no reply within the timeout");
    }
    SleepUntil(replies_.front().ready_ns);
    Reply& r = replies_.front();
    const std::size_t n = std::min(r.bytes.size(), buffer.size());
    std::copy(r.bytes.begin(), r.bytes.begin() + static_cast<std::ptrdiff_t>(n), buffer.begin());
    spare_.push_back(std::move(r.bytes));
    replies_.pop_front();
    return n;
  }

  std::string Name() const override { return "in-process simulator"; }
  std::int64_t sent() const { return sent_; }

 private:
  // The simulator's time for a frame sent at wall time `now`.
  std::int64_t SimClock(std::int64_t now) {
    if (max_step_ns_ <= 0) return now;
    if (last_wall_ns_ == 0) {
      sim_ns_ = now;
    } else {
      sim_ns_ += std::min(now - last_wall_ns_, max_step_ns_);
    }
    last_wall_ns_ = now;
    return sim_ns_;
  }

  struct Reply {
    std::int64_t ready_ns = 0;
    std::vector<std::uint8_t> bytes;
  };
  SlaveChain& chain_;
  double drop_rate_;
  Rng rng_;
  ethercat::Frame frame_;
  std::deque<Reply> replies_;
  std::vector<std::vector<std::uint8_t>> spare_;  // recycled buffers: no allocation when warm
  std::int64_t sent_ = 0;
  std::int64_t max_step_ns_ = 0, last_wall_ns_ = 0, sim_ns_ = 0;
};

}  // namespace

absl::StatusOr<std::unique_ptr<InProcessBus>> InProcessBus::Start(const SimOptions& options,
                                                                  std::int64_t max_clock_step_ns) {
  absl::StatusOr<std::unique_ptr<SlaveChain>> chain = SlaveChain::Create(options);
  if (!chain.ok()) return chain.status();
  std::unique_ptr<InProcessBus> bus(new InProcessBus());
  bus->chain_ = *std::move(chain);
  bus->transport_ = std::make_unique<SyncTransport>(*bus->chain_, options.drop_rate, options.seed,
                                                    max_clock_step_ns);
  return bus;
}

InProcessBus::~InProcessBus() = default;

std::int64_t InProcessBus::frames_sent() const {
  return static_cast<const SyncTransport&>(*transport_).sent();
}

}  // namespace inkcell::ecat_sim
