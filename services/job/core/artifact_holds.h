// Holds on a job's artifacts: what every stage wrote for it (the scan result, the plan, the
// trajectory, the execution's feedback, the camera's images) is held while the job runs and, when
// it becomes REJECTED, FAILED or IN_DOUBT, until an operator releases it
// (JobService.ReleaseArtifacts); the stages' janitors (common/retention.h) keep whatever is held.
//   - In use: from SCANNED to INSPECTED, each artifact the job has so far is held for the reason
//     "job <id> in use"; PASSED and CANCELLED drop that reason. A stage's lease does not do
//     this: a ball can wait for its camera or its turn longer than the lease (a soak with
//     lease_hours=0 lost a ball's feedback while the ball waited 91 s for its images).
//   - Failed: REJECTED, FAILED and IN_DOUBT hold everything for "job <id> <STATE>", which
//     replaces the job's in-use reason, until an operator releases the job's artifacts.
// A hold is a set of reasons (retention.h): an artifact two jobs share (a content-addressed scan,
// the images of a ball inked a second time) stays held while either job holds it, and
// releasing one job's artifacts drops only that job's reasons.
//
// How a stage learns of a hold: through the data layout the cell already shares. The stage
// services of one cell read each other's directories (planning reads DIR/scan/scans, motion
// DIR/planning/plans, inspection the camera's images: one volume in deploy/compose.yaml, one
// claim mounted by every pod of the cell on its node in deploy/k8s), and a janitor keeps
// whatever has a file DIR/.holds/NAME.
// So the job service writes that file itself (HoldArtifact, atomic) in each kind's directory,
// named by --hold-dirs. That needs no call to a stage that may be down or restarting when the job
// fails, survives every restart (the hold is a file, not a process's memory), and a hold written
// twice is the same hold. A hold that cannot be written is logged; the artifact's lease (6 h by
// default) still protects it meanwhile, and the next start holds every IN_DOUBT job again and
// releases the in-use holds of jobs that ended while the service was stopping (PASSED,
// CANCELLED, or gone from the store).
//
// The artifacts' names come from the job's stored stage results: scan → its scan_result_id,
// plan → plan_id, trajectory → trajectory_id, execution → the directory of its feedback_csv_path,
// and the ball id for the camera's images (DIR/<ball_id>, camera.h).
//
//   INKCELL_ASSIGN_OR_RETURN(HoldDirs dirs, ParseHoldDirs("scans=/data/scan/scans,"
//                                                         "images=/data/camera"));
//   HoldingJobStore store(std::move(inner), dirs, log);   // holds as jobs run and fail
//   ReleaseReport r = ReleaseJobArtifacts(dirs, store, job);  // the operator's release
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "services/job/core/forwarding_job_store.h"
#include "services/job/core/job_store.h"

namespace inkcell::job {

/// Artifact kind (the janitors' names: scans, plans, trajectories, executions, images) →
/// its directory as this job service sees it.
using HoldDirs = std::map<std::string, std::string>;

/// The kinds a job has artifacts of, in stage order.
extern const char* const kHoldKinds[5];

/// Parses "KIND=DIR,KIND=DIR" (kinds of kHoldKinds, absolute directories). "" = no holds.
/// INVALID_ARGUMENT naming --hold-dirs and the part that is wrong.
absl::StatusOr<HoldDirs> ParseHoldDirs(absl::string_view spec);

/// True for the states whose artifacts are held until an operator releases them: REJECTED,
/// FAILED, IN_DOUBT.
bool HoldsArtifacts(JobState state);
/// True for the states of a running job whose artifacts are held in use: SCANNED, PLANNED,
/// EXECUTING, EXECUTED, INSPECTED.
bool HoldsInUse(JobState state);
/// The reason of an in-use hold: "job <id> in use".
std::string InUseHoldReason(const std::string& job_id);

struct JobArtifactRef {
  std::string kind;  ///< kHoldKinds
  std::string name;  ///< the entry in that kind's directory
};

/// The artifacts `job` has in the kinds of `dirs`, read from its stored results (a stage it
/// never reached has none). Store errors other than NOT_FOUND are returned.
absl::StatusOr<std::vector<JobArtifactRef>> ArtifactsOfJob(const HoldDirs& dirs, JobStore& store,
                                                           const Job& job);

/// Holds every artifact of `job` (reason: the job id and its state). The first error, after
/// trying all.
absl::Status HoldJobArtifacts(const HoldDirs& dirs, JobStore& store, const Job& job);

/// Holds every artifact of the running `job` in use (InUseHoldReason), writing only the holds
/// that do not say so already. The first error, after trying all.
absl::Status HoldJobArtifactsInUse(const HoldDirs& dirs, JobStore& store, const Job& job);

/// Releases the holds of `job`'s artifacts that are its in-use holds; any other hold of the
/// same name (another job's, a failed one's) stays. The first error, after trying all.
absl::Status ReleaseJobArtifactsInUse(const HoldDirs& dirs, JobStore& store, const Job& job);

/// Releases every in-use hold in `dirs` whose job is PASSED, CANCELLED or not in the store (it
/// ended while the job service was stopping, between its change and the release). Returns how
/// many were released; the first error, after trying all.
absl::StatusOr<int> ReleaseStaleInUseHolds(const HoldDirs& dirs, JobStore& store);

struct ReleasedArtifact {
  std::string kind, name;
  bool present = false;  ///< still on disk when released (false: removed before it was held)
};

/// Drops `job`'s reasons from the holds of its artifacts (another job's reason on a shared one
/// stays); what was released, in stage order.
absl::StatusOr<std::vector<ReleasedArtifact>> ReleaseJobArtifacts(const HoldDirs& dirs,
                                                                  JobStore& store, const Job& job);

/// The JSON list the job's metrics keep under "released_artifacts":
/// [{"kind":..,"name":..,"present":..}], and the text of the release's event.
std::string ReleasedArtifactsJson(const std::vector<ReleasedArtifact>& released);
std::string ReleasedArtifactsText(const std::vector<ReleasedArtifact>& released);

/// A JobStore that holds a job's artifacts in use while changes leave it running, releases
/// those holds when one leaves it PASSED or CANCELLED, and holds everything when one leaves it
/// REJECTED, FAILED or IN_DOUBT (whoever makes the change: the orchestrator, an operator, the
/// recovery at start, which also holds every job already IN_DOUBT and releases stale in-use
/// holds). Everything else is forwarded unchanged. Holds are rewritten one change at a time (a
/// mutex): a hold's reasons are read, changed and written back (retention.h).
class HoldingJobStore final : public ForwardingJobStore {
 public:
  HoldingJobStore(std::unique_ptr<JobStore> inner, HoldDirs dirs,
                  std::function<void(absl::string_view line)> log);

  absl::StatusOr<Job> Transition(const TransitionRequest& request) override;
  absl::StatusOr<std::vector<Job>> RecoverOnStart() override;

 private:
  void Hold(const Job& job);
  HoldDirs dirs_;
  std::mutex mu_;  // one change's holds at a time
  std::function<void(absl::string_view)> log_;
};

}  // namespace inkcell::job
