#include "sim/ecat/in_process_bus.h"

#include <algorithm>
#include <deque>
#include <vector>

#include "common/random.h"
#include "services/motion/ethercat/frame.h"

namespace inkcell::ecat_sim {

namespace {

// A frame's time on a 100 Mbit/s wire, ns: preamble + SFD (8), the frame padded to 60 bytes,
// FCS (4) and the inter-frame gap (12), 80 ns a byte. Virtual time only: on the wall clock the
// host's own time passes instead.
std::int64_t WireNs(std::size_t frame_bytes) {
  return static_cast<std::int64_t>(std::max<std::size_t>(frame_bytes, 60) + 24) * 80;
}

class SyncTransport final : public ethercat::FrameTransport {
 public:
  SyncTransport(SlaveChain& chain, double drop_rate, std::uint64_t seed, ethercat::Clock& clock,
                bool virtual_time)
      : chain_(chain), drop_rate_(drop_rate), rng_(seed, 17), clock_(clock), wire_(virtual_time) {}

  absl::Status Send(std::span<const std::uint8_t> bytes) override {
    ++sent_;
    if (drop_rate_ > 0 && rng_.Uniform() < drop_rate_) return absl::OkStatus();
    if (chain_.TakeBurstDrop()) return absl::OkStatus();  // the drop fault's burst
    if (!ethercat::DecodeFrameInto(bytes, frame_).ok()) return absl::OkStatus();  // as a wire
    const std::int64_t now = clock_.NowNs();
    chain_.ProcessFrame(frame_, now);
    Reply r;
    if (!spare_.empty()) {
      r.bytes = std::move(spare_.back());
      spare_.pop_back();
    }
    r.ready_ns = now + std::int64_t{chain_.reply_delay_ms()} * 1'000'000 +
                 (wire_ ? WireNs(bytes.size()) : 0);
    if (ethercat::EncodeFrameInto(frame_, r.bytes).ok()) replies_.push_back(std::move(r));
    return absl::OkStatus();
  }

  absl::StatusOr<std::size_t> Receive(std::span<std::uint8_t> buffer,
                                      absl::Duration timeout) override {
    const std::int64_t deadline = clock_.NowNs() + absl::ToInt64Nanoseconds(timeout);
    if (replies_.empty() || replies_.front().ready_ns > deadline) {
      clock_.SleepUntilNs(deadline);
      return absl::DeadlineExceededError("in-process simulator: no reply within the timeout");
    }
    clock_.SleepUntilNs(replies_.front().ready_ns);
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
  struct Reply {
    std::int64_t ready_ns = 0;
    std::vector<std::uint8_t> bytes;
  };
  SlaveChain& chain_;
  double drop_rate_;
  Rng rng_;
  ethercat::Clock& clock_;
  bool wire_;  // add the wire time to every reply (virtual time)
  ethercat::Frame frame_;
  std::deque<Reply> replies_;
  std::vector<std::vector<std::uint8_t>> spare_;  // recycled buffers: no allocation when warm
  std::int64_t sent_ = 0;
};

}  // namespace

absl::StatusOr<std::unique_ptr<InProcessBus>> InProcessBus::Start(const SimOptions& options,
                                                                  SimTime time) {
  absl::StatusOr<std::unique_ptr<SlaveChain>> chain = SlaveChain::Create(options);
  if (!chain.ok()) return chain.status();
  std::unique_ptr<InProcessBus> bus(new InProcessBus());
  bus->time_ = time;
  const bool virtual_time = time != SimTime::kWall;
  if (virtual_time) {
    bus->virtual_clock_ = std::make_unique<ethercat::VirtualClock>(
        1'000'000'000, time == SimTime::kVirtualPaced ? 1.0 : 0.0);
    bus->clock_ = bus->virtual_clock_.get();
  } else {
    bus->clock_ = &ethercat::DefaultMonotonicClock();
  }
  bus->chain_ = *std::move(chain);
  bus->transport_ = std::make_unique<SyncTransport>(*bus->chain_, options.drop_rate, options.seed,
                                                    *bus->clock_, virtual_time);
  return bus;
}

InProcessBus::~InProcessBus() = default;

std::int64_t InProcessBus::frames_sent() const {
  return static_cast<const SyncTransport&>(*transport_).sent();
}

}  // namespace inkcell::ecat_sim
