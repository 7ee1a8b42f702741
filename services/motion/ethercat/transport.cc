#include "services/motion/ethercat/transport.h"

#include <arpa/inet.h>
#include <linux/if_packet.h>
#include <net/ethernet.h>
#include <net/if.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <vector>

#include "absl/strings/str_cat.h"
#include "services/motion/ethercat/registers.h"

namespace inkcell::ethercat {

namespace {

// ---- in-memory link -------------------------------------------------------------------------

// One direction of the link.
struct Queue {
  std::mutex mu;
  std::condition_variable cv;
  std::deque<std::vector<std::uint8_t>> frames;
  std::vector<std::vector<std::uint8_t>> spare;  // recycled buffers: no allocation when warm
  bool closed = false;
};

struct Link {
  Queue a_to_b, b_to_a;
};

class InMemoryEnd final : public FrameTransport {
 public:
  InMemoryEnd(std::shared_ptr<Link> link, bool is_a, std::size_t max_queued)
      : link_(std::move(link)), is_a_(is_a), max_queued_(max_queued) {}
  ~InMemoryEnd() override {
    for (Queue* q : {&out(), &in()}) {
      std::lock_guard<std::mutex> lock(q->mu);
      q->closed = true;
      q->cv.notify_all();
    }
  }

  absl::Status Send(std::span<const std::uint8_t> frame) override {
    Queue& q = out();
    std::lock_guard<std::mutex> lock(q.mu);
    if (q.closed) return absl::UnavailableError(absl::StrCat(Name(), ": link closed"));
    if (q.frames.size() >= max_queued_) return absl::OkStatus();  // dropped, as on a wire
    std::vector<std::uint8_t> buf;
    if (!q.spare.empty()) {
      buf = std::move(q.spare.back());
      q.spare.pop_back();
    }
    buf.assign(frame.begin(), frame.end());
    q.frames.push_back(std::move(buf));
    q.cv.notify_one();
    return absl::OkStatus();
  }

  absl::StatusOr<std::size_t> Receive(std::span<std::uint8_t> buffer,
                                      absl::Duration timeout) override {
    Queue& q = in();
    std::unique_lock<std::mutex> lock(q.mu);
    const auto deadline = std::chrono::steady_clock::now() + absl::ToChronoNanoseconds(timeout);
    while (q.frames.empty() && !q.closed) {
      if (q.cv.wait_until(lock, deadline) == std::cv_status::timeout && q.frames.empty()) {
        return absl::DeadlineExceededError(
            absl::StrCat(Name(), ": no frame within ", absl::FormatDuration(timeout)));
      }
    }
    if (q.frames.empty()) return absl::UnavailableError(absl::StrCat(Name(), ": link closed"));
    std::vector<std::uint8_t> f = std::move(q.frames.front());
    q.frames.pop_front();
    const std::size_t n = std::min(f.size(), buffer.size());
    std::copy(f.begin(), f.begin() + static_cast<std::ptrdiff_t>(n), buffer.begin());
    q.spare.push_back(std::move(f));
    return n;
  }

  std::string Name() const override { return is_a_ ? "in-memory A" : "in-memory B"; }

 private:
  Queue& out() { return is_a_ ? link_->a_to_b : link_->b_to_a; }
  Queue& in() { return is_a_ ? link_->b_to_a : link_->a_to_b; }

  std::shared_ptr<Link> link_;  // shared by the two ends by design: either may go first
  bool is_a_;
  std::size_t max_queued_;
};

// ---- raw socket -----------------------------------------------------------------------------

absl::Status ErrnoStatus(const std::string& what, int err) {
  const std::string msg = absl::StrCat(what, ": ", std::strerror(err));
  if (err == EPERM || err == EACCES) {
    return absl::PermissionDeniedError(absl::StrCat(msg, " (raw sockets need root/CAP_NET_RAW)"));
  }
  if (err == ENODEV || err == ENXIO) return absl::NotFoundError(msg);
  return absl::UnavailableError(msg);
}

class RawSocket final : public FrameTransport {
 public:
  RawSocket(int fd, std::string name) : fd_(fd), name_(std::move(name)) {}
  ~RawSocket() override { ::close(fd_); }

  absl::Status Send(std::span<const std::uint8_t> frame) override {
    const ssize_t n = ::send(fd_, frame.data(), frame.size(), 0);
    if (n < 0) return ErrnoStatus(absl::StrCat(name_, ": send"), errno);
    if (static_cast<std::size_t>(n) != frame.size()) {
      return absl::UnavailableError(absl::StrCat(name_, ": short send of ", n, " bytes"));
    }
    return absl::OkStatus();
  }

  absl::StatusOr<std::size_t> Receive(std::span<std::uint8_t> buffer,
                                      absl::Duration timeout) override {
    const absl::Time deadline = absl::Now() + timeout;
    while (true) {
      const absl::Duration left = deadline - absl::Now();
      // poll() has millisecond resolution; round up so short timeouts still wait.
      const int ms = left <= absl::ZeroDuration()
                         ? 0
                         : static_cast<int>(absl::ToInt64Microseconds(left) / 1000 + 1);
      pollfd p{fd_, POLLIN, 0};
      const int r = ::poll(&p, 1, ms);
      if (r < 0) {
        if (errno == EINTR) continue;
        return ErrnoStatus(absl::StrCat(name_, ": poll"), errno);
      }
      if (r == 0) {
        return absl::DeadlineExceededError(
            absl::StrCat(name_, ": no frame within ", absl::FormatDuration(timeout)));
      }
      sockaddr_ll from{};
      socklen_t from_len = sizeof(from);
      const ssize_t n = ::recvfrom(fd_, buffer.data(), buffer.size(), MSG_TRUNC,
                                   reinterpret_cast<sockaddr*>(&from), &from_len);
      if (n < 0) {
        if (errno == EINTR || errno == EAGAIN) continue;
        return ErrnoStatus(absl::StrCat(name_, ": recv"), errno);
      }
      if (from.sll_pkttype == PACKET_OUTGOING) continue;  // our own frame, looped back
      if (ntohs(from.sll_protocol) != kEtherType) continue;
      return std::min(static_cast<std::size_t>(n), buffer.size());
    }
  }

  std::string Name() const override { return name_; }

 private:
  int fd_;
  std::string name_;
};

}  // namespace

std::pair<std::unique_ptr<FrameTransport>, std::unique_ptr<FrameTransport>> CreateInMemoryLink(
    std::size_t max_queued) {
  auto link = std::make_shared<Link>();
  return {std::make_unique<InMemoryEnd>(link, true, max_queued),
          std::make_unique<InMemoryEnd>(link, false, max_queued)};
}

absl::StatusOr<std::unique_ptr<FrameTransport>> OpenRawSocket(const std::string& interface) {
  if (interface.empty() || interface.size() >= IFNAMSIZ) {
    return absl::InvalidArgumentError(
        absl::StrCat("interface: '", interface, "' is not a valid interface name"));
  }
  const unsigned ifindex = ::if_nametoindex(interface.c_str());
  if (ifindex == 0) {
    return absl::NotFoundError(absl::StrCat("interface '", interface, "' does not exist"));
  }
  const int fd = ::socket(AF_PACKET, SOCK_RAW | SOCK_CLOEXEC, htons(kEtherType));
  if (fd < 0) return ErrnoStatus(absl::StrCat(interface, ": socket"), errno);
  auto fail = [&](const char* what) {
    const int err = errno;
    ::close(fd);
    return ErrnoStatus(absl::StrCat(interface, ": ", what), err);
  };
  sockaddr_ll addr{};
  addr.sll_family = AF_PACKET;
  addr.sll_protocol = htons(kEtherType);
  addr.sll_ifindex = static_cast<int>(ifindex);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) < 0) return fail("bind");
  packet_mreq mreq{};
  mreq.mr_ifindex = static_cast<int>(ifindex);
  mreq.mr_type = PACKET_MR_PROMISC;
  if (::setsockopt(fd, SOL_PACKET, PACKET_ADD_MEMBERSHIP, &mreq, sizeof(mreq)) < 0) {
    return fail("promiscuous mode");
  }
#ifdef PACKET_IGNORE_OUTGOING
  int one = 1;
  // Older kernels lack the option; Receive() also skips PACKET_OUTGOING frames itself.
  (void)::setsockopt(fd, SOL_PACKET, PACKET_IGNORE_OUTGOING, &one, sizeof(one));
#endif
  return std::unique_ptr<FrameTransport>(std::make_unique<RawSocket>(fd, interface));
}

}  // namespace inkcell::ethercat
