#include "services/job/server/refusal_audit.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "absl/time/clock.h"
#include "common/rpc/log.h"

namespace inkcell::job {

bool IsAuditedJobMethod(absl::string_view method) {
  absl::string_view name = method;
  if (absl::ConsumePrefix(&name, "/")) {
    if (!absl::ConsumePrefix(&name, "inkcell.v1.JobService/")) return false;
  }
  for (const char* m :
       {"CreateJob", "CancelJob", "ResolveInDoubt", "ReleaseArtifacts", "CreateRecipe"}) {
    if (name == m) return true;
  }
  return false;
}

AuditRecord RefusalRecord(const rpc::RefusedCall& call) {
  AuditRecord a;
  if (call.identity.has_value()) {
    a.identity = call.identity->name;
    a.role = rpc::RoleName(call.identity->role);
  }
  a.peer = call.peer;
  absl::string_view name = call.method;
  const std::size_t slash = name.rfind('/');
  if (slash != absl::string_view::npos) name.remove_prefix(slash + 1);
  a.method = std::string(name);
  a.target = call.job_id;
  a.code = absl::StatusCodeToString(call.status.code());
  a.message = absl::StrCat("refused by the token check: ", call.status.message());
  return a;
}

RefusalAudit::RefusalAudit(JobStore& store, RefusalAuditOptions options)
    : store_(store), options_(options), writer_([this] { Run(); }) {}

RefusalAudit::~RefusalAudit() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  cv_.notify_all();
  writer_.join();
}

rpc::RefusalObserver RefusalAudit::Observer() {
  return [this](const rpc::RefusedCall& call) { Offer(call); };
}

void RefusalAudit::Offer(const rpc::RefusedCall& call) {
  // Nobody to name (no token, an unknown one): counted and logged by the server, not recorded,
  // so a flood of guesses cannot fill the trail.
  if (!IsAuditedJobMethod(call.method) || !call.identity.has_value()) return;
  AuditRecord a = RefusalRecord(call);
  a.at_ms = absl::ToUnixMillis(absl::Now());  // when refused, not when written
  bool log_drop = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stop_) return;
    if (queue_.size() >= options_.capacity) {
      ++dropped_;
      log_drop = !dropping_;
      dropping_ = true;
    } else {
      dropping_ = false;
      queue_.push_back(std::move(a));
    }
  }
  if (log_drop) {
    rpc::Log(rpc::LogLevel::kWarning,
             "audit queue full: refused calls are counted but not recorded until it drains");
  }
  cv_.notify_one();
}

std::uint64_t RefusalAudit::dropped() const {
  std::lock_guard<std::mutex> lock(mu_);
  return dropped_;
}

void RefusalAudit::Run() {
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    cv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
    if (queue_.empty()) return;  // stop_ with nothing left
    AuditRecord a = std::move(queue_.front());
    queue_.pop_front();
    lock.unlock();
    if (absl::Status s = store_.AppendAudit(a); !s.ok()) {
      rpc::LogFields f;
      f.method = a.method;
      f.code = absl::StatusCodeToString(s.code());
      f.detail = s.message();
      rpc::Log(rpc::LogLevel::kError, "audit record not written", f);
    }
    lock.lock();
  }
}

}  // namespace inkcell::job
