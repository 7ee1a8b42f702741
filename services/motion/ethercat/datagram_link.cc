#include "services/motion/ethercat/datagram_link.h"

#include "absl/strings/str_cat.h"

namespace inkcell::ethercat {

DatagramLink::DatagramLink(FrameTransport& transport, Clock& clock)
    : transport_(transport), clock_(clock) {
  tx_.reserve(kMaxFrameBytes);
  reply_.datagrams.reserve(8);
  single_.datagrams.resize(1);
}

absl::Status DatagramLink::Transact(Frame& frame, absl::Duration timeout, absl::string_view what) {
  if (frame.datagrams.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": frame without datagrams"));
  }
  const std::uint8_t index = next_index_++;
  for (Datagram& d : frame.datagrams) {
    d.index = index;
    d.wkc = 0;
  }
  if (absl::Status s = EncodeFrameInto(frame, tx_); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": ", s.message()));
  }
  if (absl::Status s = transport_.Send(tx_); !s.ok()) return s;
  ++stats_.frames_sent;
  const std::int64_t deadline_ns = clock_.NowNs() + absl::ToInt64Nanoseconds(timeout);
  while (true) {
    const std::int64_t now_ns = clock_.NowNs();
    if (now_ns >= deadline_ns) break;
    absl::StatusOr<std::size_t> n =
        transport_.Receive(rx_, absl::Nanoseconds(deadline_ns - now_ns));
    if (!n.ok()) {
      if (absl::IsDeadlineExceeded(n.status())) break;
      return n.status();
    }
    if (!DecodeFrameInto(std::span<const std::uint8_t>(rx_.data(), *n), reply_).ok()) {
      ++stats_.malformed_replies;
      continue;
    }
    if (reply_.datagrams.empty() || reply_.datagrams[0].index != index) {
      ++stats_.stale_replies;
      continue;
    }
    if (reply_.datagrams.size() != frame.datagrams.size()) {
      return absl::UnavailableError(absl::StrCat(what, ": reply has ", reply_.datagrams.size(),
                                                 " datagrams, the request ",
                                                 frame.datagrams.size()));
    }
    for (std::size_t i = 0; i < frame.datagrams.size(); ++i) {
      Datagram& d = frame.datagrams[i];
      const Datagram& r = reply_.datagrams[i];
      if (r.command != d.command || r.data.size() != d.data.size()) {
        return absl::UnavailableError(absl::StrCat(
            what, ": reply datagram ", i, " is ", CommandName(r.command), " with ", r.data.size(),
            " bytes, the request ", CommandName(d.command), " with ", d.data.size()));
      }
      std::copy(r.data.begin(), r.data.end(), d.data.begin());
      d.wkc = r.wkc;
      d.address = r.address;  // auto-increment ADPs come back incremented
    }
    ++stats_.replies;
    return absl::OkStatus();
  }
  ++stats_.timeouts;
  return absl::DeadlineExceededError(absl::StrCat(
      what, ": no reply within ", absl::FormatDuration(timeout), " on ", transport_.Name()));
}

absl::Status DatagramLink::TransactWithRetries(Frame& frame, absl::Duration timeout, int retries,
                                               absl::string_view what) {
  if (retries > 0) retry_copy_ = frame;
  absl::Status s;
  for (int attempt = 0; attempt <= retries; ++attempt) {
    if (attempt > 0) frame = retry_copy_;
    s = Transact(frame, timeout, what);
    if (!absl::IsDeadlineExceeded(s)) return s;
  }
  if (retries > 0) {
    return absl::DeadlineExceededError(absl::StrCat(s.message(), " (", retries + 1, " attempts)"));
  }
  return s;
}

absl::StatusOr<std::uint16_t> DatagramLink::Read(Command command, std::uint32_t address,
                                                 std::span<std::uint8_t> out, int retries,
                                                 absl::string_view what) {
  Datagram& d = single_.datagrams[0];
  d.command = command;
  d.address = address;
  d.data.assign(out.size(), 0);
  if (absl::Status s = TransactWithRetries(single_, timeout_, retries, what); !s.ok()) return s;
  std::copy(single_.datagrams[0].data.begin(), single_.datagrams[0].data.end(), out.begin());
  return single_.datagrams[0].wkc;
}

absl::StatusOr<std::uint16_t> DatagramLink::Write(Command command, std::uint32_t address,
                                                  std::span<const std::uint8_t> data, int retries,
                                                  absl::string_view what) {
  Datagram& d = single_.datagrams[0];
  d.command = command;
  d.address = address;
  d.data.assign(data.begin(), data.end());
  if (absl::Status s = TransactWithRetries(single_, timeout_, retries, what); !s.ok()) return s;
  return single_.datagrams[0].wkc;
}

absl::Status CheckWkc(std::uint16_t wkc, std::uint16_t expected, absl::string_view what) {
  if (wkc == expected) return absl::OkStatus();
  return absl::UnavailableError(
      absl::StrCat(what, ": working counter ", wkc, ", expected ", expected));
}

}  // namespace inkcell::ethercat
