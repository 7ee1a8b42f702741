// The datagram exchange layer of the master: sends one frame with one or more datagrams over a
// FrameTransport and waits for its reply, matched by the datagram index (replies with another
// index, e.g. late answers to an earlier frame, are dropped). Config traffic retries a lost
// reply; cyclic traffic does not (one attempt, the caller decides). Buffers are reused, so a
// warmed-up Transact() does not allocate.
//
//   DatagramLink link(transport);
//   std::uint8_t count[2];
//   INKCELL_ASSIGN_OR_RETURN(std::uint16_t wkc,
//       link.Read(Command::kBrd, Address(0, reg::kType), count, /*retries=*/3));
//   // wkc = number of slaves
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"
#include "services/motion/ethercat/clock.h"
#include "services/motion/ethercat/frame.h"
#include "services/motion/ethercat/transport.h"

namespace inkcell::ethercat {

/// The 32-bit address of a physical command: ADP (position or station) in the low half, the
/// register offset ADO in the high half.
constexpr std::uint32_t Address(std::uint16_t adp, std::uint16_t ado) {
  return static_cast<std::uint32_t>(adp) | (static_cast<std::uint32_t>(ado) << 16);
}
/// ADP of auto-increment addressing for the slave at chain position `position` (0-based):
/// the slave that sees ADP 0 answers, every slave increments it on the way.
constexpr std::uint16_t AutoIncrementAdp(int position) {
  return static_cast<std::uint16_t>(-position);
}

/// Counters of one link, for diagnostics and the benchmark.
struct LinkStats {
  std::uint64_t frames_sent = 0;
  std::uint64_t replies = 0;
  std::uint64_t timeouts = 0;       ///< a frame without a matching reply in time
  std::uint64_t stale_replies = 0;  ///< frames with another index, dropped
  std::uint64_t malformed_replies = 0;
};

class DatagramLink {
 public:
  /// `transport` and `clock` must outlive the link. Reply timeouts are measured on `clock`,
  /// which must be the one the transport waits on (the wall for a socket, the in-process
  /// simulator's VirtualClock for it).
  explicit DatagramLink(FrameTransport& transport, Clock& clock = DefaultMonotonicClock());

  /// Sends `frame` once and waits up to `timeout` for the reply whose first datagram has the
  /// index assigned here (all datagrams of the frame get it). On success the frame holds the
  /// reply (data and working counters). DEADLINE_EXCEEDED when no reply came in time
  /// (the message names `what`), UNAVAILABLE for a closed link, INVALID_ARGUMENT for a frame
  /// that does not encode; a reply whose datagram count or commands differ from the request is
  /// UNAVAILABLE (a corrupted wire).
  absl::Status Transact(Frame& frame, absl::Duration timeout, absl::string_view what);
  /// As Transact, resending up to `retries` more times after a timeout (config traffic only;
  /// the request is reset from a copy before each retry).
  absl::Status TransactWithRetries(Frame& frame, absl::Duration timeout, int retries,
                                   absl::string_view what);

  /// One read datagram (APRD, FPRD, BRD, LRD); `out` receives the data. Returns the working
  /// counter. Errors as TransactWithRetries.
  absl::StatusOr<std::uint16_t> Read(Command command, std::uint32_t address,
                                     std::span<std::uint8_t> out, int retries,
                                     absl::string_view what);
  /// One write datagram (APWR, FPWR, BWR, LWR). Returns the working counter.
  absl::StatusOr<std::uint16_t> Write(Command command, std::uint32_t address,
                                      std::span<const std::uint8_t> data, int retries,
                                      absl::string_view what);

  /// Default timeout of Read/Write.
  void set_timeout(absl::Duration t) { timeout_ = t; }
  absl::Duration timeout() const { return timeout_; }
  const LinkStats& stats() const { return stats_; }
  FrameTransport& transport() { return transport_; }
  Clock& clock() { return clock_; }

 private:
  FrameTransport& transport_;
  Clock& clock_;
  absl::Duration timeout_ = absl::Milliseconds(20);
  std::uint8_t next_index_ = 0;
  std::vector<std::uint8_t> tx_;
  std::array<std::uint8_t, kMaxFrameBytes> rx_{};
  Frame reply_;
  Frame single_;  // scratch frame of Read/Write
  Frame retry_copy_;
  LinkStats stats_;
};

/// Working-counter check for config traffic: OK when `wkc == expected`, otherwise
/// UNAVAILABLE "WHAT: working counter N, expected M" (a slave did not answer).
absl::Status CheckWkc(std::uint16_t wkc, std::uint16_t expected, absl::string_view what);

}  // namespace inkcell::ethercat
