// Frame transports: how EtherCAT frames reach the wire. The master and the slave simulator talk
// through this interface only, so the same code runs on a raw socket bound to a network
// interface (real drives, or the simulator on the other end of a veth pair) and on an
// in-memory link inside one process (unit tests).
//
//   absl::StatusOr<std::unique_ptr<FrameTransport>> t = OpenRawSocket("veth0");
//   INKCELL_RETURN_IF_ERROR((*t)->Send(bytes));
//   std::array<std::uint8_t, kMaxFrameBytes> buf;
//   absl::StatusOr<std::size_t> n = (*t)->Receive(buf, absl::Milliseconds(1));
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"

namespace inkcell::ethercat {

/// Sends and receives whole Ethernet frames (destination MAC first, no FCS).
/// Thread-compatible: one thread sends and receives on a transport at a time.
class FrameTransport {
 public:
  virtual ~FrameTransport() = default;
  /// Sends one frame. UNAVAILABLE when the link is down or closed.
  virtual absl::Status Send(std::span<const std::uint8_t> frame) = 0;
  /// Waits up to `timeout` for one EtherCAT frame (other EtherTypes and the transport's own
  /// outgoing frames are skipped) and copies it into `buffer`. Returns the frame's length;
  /// DEADLINE_EXCEEDED when nothing arrived in time; UNAVAILABLE when the link is closed.
  /// A frame longer than `buffer` is truncated to it (its length is then buffer.size()).
  virtual absl::StatusOr<std::size_t> Receive(std::span<std::uint8_t> buffer,
                                              absl::Duration timeout) = 0;
  /// Human-readable name for logs ("veth0", "in-memory A").
  virtual std::string Name() const = 0;
};

/// Two connected in-memory endpoints: what one sends, the other receives, in order. Each
/// direction queues at most `max_queued` frames; further frames are dropped (as on a wire whose
/// receiver is not reading). Closing (destroying) one end makes the other's calls UNAVAILABLE.
std::pair<std::unique_ptr<FrameTransport>, std::unique_ptr<FrameTransport>> CreateInMemoryLink(
    std::size_t max_queued = 64);

/// Opens an AF_PACKET raw socket for EtherType 0x88A4 on `interface` (promiscuous, own outgoing
/// frames ignored). NOT_FOUND for an unknown interface, PERMISSION_DENIED without CAP_NET_RAW
/// (run as root), UNAVAILABLE for other socket errors; the message names the interface.
absl::StatusOr<std::unique_ptr<FrameTransport>> OpenRawSocket(const std::string& interface);

}  // namespace inkcell::ethercat
