// Puts the job service's calls that the token check refused (rpc::RefusedCall, server.h) into
// the audit trail (audit_record.h). The observer runs on gRPC's authentication thread, which
// must never wait on the store, so it only queues: at most `capacity` records wait, one thread
// appends them, and what a flood of refusals leaves over is counted as dropped (and logged once
// per burst) rather than held in memory. Only the state-changing methods are recorded
// (IsAuditedJobMethod), and only for a known token (PERMISSION_DENIED, or an expired token's
// UNAUTHENTICATED); every refusal is counted in the server's metrics anyway.
//
//   RefusalAudit refusals(store, {});
//   auto server = daemon.CreateServer(refusals.Observer());   // refusals outlives the server
#pragma once

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <thread>

#include "absl/strings/string_view.h"
#include "common/rpc/server.h"
#include "services/job/core/job_store.h"

namespace inkcell::job {

/// True for the JobService methods that change state (and so are audited), by full name
/// ("/inkcell.v1.JobService/CancelJob") or method name ("CancelJob").
bool IsAuditedJobMethod(absl::string_view method);

/// The audit record of a refused call: who (when the token is known), the connection, the
/// method name, the job the client named, the code and the message.
AuditRecord RefusalRecord(const rpc::RefusedCall& call);

struct RefusalAuditOptions {
  std::size_t capacity = 1000;  ///< records waiting at most
};

class RefusalAudit {
 public:
  /// `store` must outlive this object; the writer thread starts here.
  RefusalAudit(JobStore& store, RefusalAuditOptions options);
  /// Writes what is queued, then stops the thread.
  ~RefusalAudit();
  RefusalAudit(const RefusalAudit&) = delete;
  RefusalAudit& operator=(const RefusalAudit&) = delete;

  /// The observer to give Daemon::CreateServer; valid while this object lives.
  rpc::RefusalObserver Observer();
  /// Queues `call` when its method is audited; never blocks on the store.
  void Offer(const rpc::RefusedCall& call);
  /// Records dropped because the queue was full.
  std::uint64_t dropped() const;

 private:
  void Run();

  JobStore& store_;
  const RefusalAuditOptions options_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<AuditRecord> queue_;
  std::uint64_t dropped_ = 0;
  bool dropping_ = false;  // in a burst of drops: logged at its start only
  bool stop_ = false;
  std::thread writer_;
};

}  // namespace inkcell::job
