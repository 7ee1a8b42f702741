#include "common/rpc/stream_limits.h"

#include <algorithm>
#include <vector>

#include "absl/strings/str_cat.h"

namespace inkcell::rpc {

StreamLimiter::StreamLimiter(std::string method, int max_streams, std::string flag)
    : method_(std::move(method)), flag_(std::move(flag)), max_(std::max(0, max_streams)) {}

absl::StatusOr<StreamSlot> StreamLimiter::Acquire() {
  int open = count_->load();
  do {
    if (open >= max_) {
      return absl::ResourceExhaustedError(
          absl::StrCat(method_, ": ", open, " streams open, the limit",
                       flag_.empty() ? "" : absl::StrCat(" (", flag_, ")"), "; retry later"));
    }
  } while (!count_->compare_exchange_weak(open, open + 1));
  return StreamSlot(count_);
}

std::int64_t IdleWatcher::NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

IdleWatcher::IdleWatcher(double idle_timeout_s)
    : timeout_s_(std::max(0.01, idle_timeout_s)), thread_([this] { Run(); }) {}

IdleWatcher::~IdleWatcher() {
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    state_->stopping = true;
  }
  state_->cv.notify_all();
  thread_.join();
}

std::unique_ptr<IdleWatcher::Handle> IdleWatcher::Watch(std::function<void()> on_idle) {
  auto entry = std::make_shared<Entry>();
  entry->on_idle = std::move(on_idle);
  entry->last_ns = NowNs();
  std::lock_guard<std::mutex> lock(state_->mu);
  const std::uint64_t id = state_->next_id++;
  state_->entries.emplace(id, entry);
  return std::unique_ptr<Handle>(new Handle(state_, id, std::move(entry)));
}

IdleWatcher::Handle::~Handle() {
  {
    std::lock_guard<std::recursive_mutex> lock(entry_->mu);  // waits for a running on_idle
    entry_->alive = false;
  }
  std::lock_guard<std::mutex> lock(state_->mu);
  state_->entries.erase(id_);
}

bool IdleWatcher::Handle::expired() const {
  std::lock_guard<std::recursive_mutex> lock(entry_->mu);
  return entry_->fired;
}

void IdleWatcher::Run() {
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(std::min(1.0, timeout_s_ / 4)));
  const auto timeout_ns = static_cast<std::int64_t>(timeout_s_ * 1e9);
  std::unique_lock<std::mutex> lock(state_->mu);
  while (!state_->stopping) {
    state_->cv.wait_for(lock, period, [this] { return state_->stopping; });
    if (state_->stopping) break;
    const std::int64_t now = NowNs();
    std::vector<std::shared_ptr<Entry>> due;
    for (const auto& [id, e] : state_->entries) {
      if (now - e->last_ns.load() > timeout_ns) due.push_back(e);
    }
    // Outside the list's mutex: on_idle may end its stream, whose handle then unregisters.
    lock.unlock();
    for (const std::shared_ptr<Entry>& e : due) {
      std::lock_guard<std::recursive_mutex> entry_lock(e->mu);
      if (!e->alive || e->fired) continue;
      e->fired = true;
      if (e->on_idle) e->on_idle();
    }
    lock.lock();
  }
}

}  // namespace inkcell::rpc
