#include "services/job/core/artifact_holds.h"

#include <sys/stat.h>

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "common/client_text.h"
#include "common/retention.h"
#include "common/sha256.h"
#include "nlohmann/json.hpp"

namespace inkcell::job {

const char* const kHoldKinds[5] = {"scans", "plans", "trajectories", "executions", "images"};

namespace {

// The stored stage result that names each kind's artifact, and the field that does.
struct KindSource {
  const char* kind;
  const char* artifact;
  const char* field;
};
constexpr KindSource kHoldSources[] = {
    {"scans", "scan", "scan_result_id"},
    {"plans", "plan", "plan_id"},
    {"trajectories", "trajectory", "trajectory_id"},
    {"executions", "execution", "feedback_csv_path"},
};

// A plain entry name (what retention.h calls an artifact), or "".
std::string PlainName(std::string name) {
  if (name.empty() || name[0] == '.' || name.find('/') != std::string::npos) return "";
  return name;
}

// DIR/<execution>/feedback.csv → <execution>.
std::string ParentDirName(const std::string& path) {
  const std::size_t slash = path.rfind('/');
  if (slash == std::string::npos || slash == 0) return "";
  const std::size_t before = path.rfind('/', slash - 1);
  return path.substr(before == std::string::npos ? 0 : before + 1,
                     slash - (before == std::string::npos ? 0 : before + 1));
}

bool Exists(const std::string& path) {
  struct stat st {};
  return ::lstat(path.c_str(), &st) == 0;
}

}  // namespace

absl::StatusOr<HoldDirs> ParseHoldDirs(absl::string_view spec) {
  HoldDirs out;
  for (absl::string_view part : absl::StrSplit(spec, ',', absl::SkipWhitespace())) {
    std::pair<absl::string_view, absl::string_view> kv = absl::StrSplit(part, '=');
    const std::string kind(absl::StripAsciiWhitespace(kv.first));
    const std::string dir(absl::StripAsciiWhitespace(kv.second));
    if (std::find_if(std::begin(kHoldKinds), std::end(kHoldKinds),
                     [&](const char* k) { return kind == k; }) == std::end(kHoldKinds)) {
      return absl::InvalidArgumentError(
          absl::StrCat("--hold-dirs: '", ClientText(part, 200),
                       "': unknown kind (scans, plans, trajectories, executions, images)"));
    }
    if (dir.empty() || dir[0] != '/') {
      return absl::InvalidArgumentError(absl::StrCat("--hold-dirs: '", ClientText(part, 200),
                                                     "': the directory must be absolute"));
    }
    if (!out.emplace(kind, dir).second) {
      return absl::InvalidArgumentError(
          absl::StrCat("--hold-dirs: '", ClientText(part, 200), "': kind given twice"));
    }
  }
  return out;
}

bool HoldsArtifacts(JobState state) {
  return state == JobState::kRejected || state == JobState::kFailed || state == JobState::kInDoubt;
}

bool HoldsInUse(JobState state) {
  return state == JobState::kScanned || state == JobState::kPlanned ||
         state == JobState::kExecuting || state == JobState::kExecuted ||
         state == JobState::kInspected;
}

namespace {

// Every reason a job gives a hold starts with this ("job ID "), so a job's reasons are found by
// it and another job's are not.
std::string JobReasonPrefix(absl::string_view job_id) { return absl::StrCat("job ", job_id, " "); }
constexpr absl::string_view kInUse = "in use";

}  // namespace

std::string InUseHoldReason(const std::string& job_id) {
  return absl::StrCat(JobReasonPrefix(job_id), kInUse);
}

absl::StatusOr<std::vector<JobArtifactRef>> ArtifactsOfJob(const HoldDirs& dirs, JobStore& store,
                                                           const Job& job) {
  std::vector<JobArtifactRef> out;
  for (const KindSource& src : kHoldSources) {
    if (dirs.count(src.kind) == 0) continue;
    absl::StatusOr<std::string> text = store.GetArtifact(job.id, src.artifact);
    if (text.status().code() == absl::StatusCode::kNotFound) continue;  // stage not reached
    if (!text.ok()) return text.status();
    const nlohmann::json j = nlohmann::json::parse(*text, nullptr, /*allow_exceptions=*/false);
    if (!j.is_object() || !j.contains(src.field) || !j[src.field].is_string()) continue;
    std::string value = j[src.field].get<std::string>();
    if (std::string(src.kind) == "executions") value = ParentDirName(value);
    if (std::string name = PlainName(value); !name.empty()) out.push_back({src.kind, name});
  }
  // An execution that never ended in a result (IN_DOUBT, stopped) left no "execution" result,
  // but its feedback is what an operator needs most: the motion service records it in
  // executions/<sha256(operation id)[0:32]> (operation_ledger.h), the operation id being the
  // orchestrator's "<job>/execute/<version of the EXECUTING change>".
  const bool executed = !out.empty() && out.back().kind == "executions";
  std::int64_t executing_version = 0;
  if (!executed && (dirs.count("executions") != 0 || dirs.count("images") != 0)) {
    absl::StatusOr<std::vector<JobEvent>> events = store.Events(job.id, 0, 1000);
    if (!events.ok()) return events.status();
    for (const JobEvent& e : *events) {
      if (e.to == JobState::kExecuting) executing_version = e.version;
    }
    if (executing_version > 0 && dirs.count("executions") != 0) {
      out.push_back(
          {"executions",
           Sha256Hex(absl::StrCat(job.id, "/execute/", executing_version)).substr(0, 32)});
    }
  }
  // The camera's images of the ball (DIR/<ball_id>), once it came to the robot.
  if (dirs.count("images") != 0 && (executed || executing_version > 0)) {
    if (std::string name = PlainName(job.ball_id); !name.empty()) out.push_back({"images", name});
  }
  return out;
}

namespace {

// Applies `change(dir, name)` to the hold of each artifact of `job`; the first error, after
// trying all.
template <typename Change>
absl::Status ChangeEachHold(const HoldDirs& dirs, JobStore& store, const Job& job, Change change) {
  absl::StatusOr<std::vector<JobArtifactRef>> refs = ArtifactsOfJob(dirs, store, job);
  if (!refs.ok()) return refs.status();
  absl::Status first;
  for (const JobArtifactRef& r : *refs) first.Update(change(dirs.at(r.kind), r.name));
  return first;
}

}  // namespace

absl::Status HoldJobArtifacts(const HoldDirs& dirs, JobStore& store, const Job& job) {
  // This job's reason replaces the one it had (in use), other jobs' reasons stay.
  const std::string own = JobReasonPrefix(job.id);
  const std::string reason = absl::StrCat(own, JobStateName(job.state));
  return ChangeEachHold(dirs, store, job, [&](const std::string& dir, const std::string& name) {
    return HoldArtifact(dir, name, reason, own);
  });
}

absl::Status HoldJobArtifactsInUse(const HoldDirs& dirs, JobStore& store, const Job& job) {
  // Each change of a running job names the artifacts it had before again; a hold that has the
  // reason already is not written again.
  const std::string reason = InUseHoldReason(job.id);
  return ChangeEachHold(dirs, store, job, [&](const std::string& dir, const std::string& name) {
    return HoldArtifact(dir, name, reason);
  });
}

absl::Status ReleaseJobArtifactsInUse(const HoldDirs& dirs, JobStore& store, const Job& job) {
  const std::string reason = InUseHoldReason(job.id);
  return ChangeEachHold(dirs, store, job, [&](const std::string& dir, const std::string& name) {
    return ReleaseHold(dir, name, reason);
  });
}

absl::StatusOr<int> ReleaseStaleInUseHolds(const HoldDirs& dirs, JobStore& store) {
  int released = 0;
  absl::Status first;
  std::map<std::string, bool> stale;  // job id → its in-use holds are stale
  auto is_stale = [&](const std::string& id) {
    auto [it, fresh] = stale.emplace(id, false);
    if (fresh) {
      absl::StatusOr<Job> j = store.GetJob(id);
      if (j.ok()) {
        it->second = j->state == JobState::kPassed || j->state == JobState::kCancelled;
      } else if (j.status().code() == absl::StatusCode::kNotFound) {
        it->second = true;
      } else {
        first.Update(j.status());
      }
    }
    return it->second;
  };
  for (const auto& [kind, dir] : dirs) {
    absl::StatusOr<std::vector<std::string>> names = ListHolds(dir);
    if (!names.ok()) {
      first.Update(names.status());
      continue;
    }
    for (const std::string& name : *names) {
      absl::StatusOr<std::vector<std::string>> reasons = HoldReasons(dir, name);
      if (!reasons.ok()) continue;  // released meanwhile
      for (const std::string& reason : *reasons) {
        absl::string_view id = reason;
        if (!absl::ConsumePrefix(&id, "job ") || !absl::ConsumeSuffix(&id, kInUse) ||
            !absl::ConsumeSuffix(&id, " ") || reason != InUseHoldReason(std::string(id))) {
          continue;
        }
        if (!is_stale(std::string(id))) continue;
        if (absl::Status s = ReleaseHold(dir, name, reason); s.ok()) {
          ++released;
        } else {
          first.Update(s);
        }
      }
    }
  }
  if (!first.ok()) return first;
  return released;
}

absl::StatusOr<std::vector<ReleasedArtifact>> ReleaseJobArtifacts(const HoldDirs& dirs,
                                                                  JobStore& store, const Job& job) {
  absl::StatusOr<std::vector<JobArtifactRef>> refs = ArtifactsOfJob(dirs, store, job);
  if (!refs.ok()) return refs.status();
  std::vector<ReleasedArtifact> out;
  for (const JobArtifactRef& r : *refs) {
    const std::string& dir = dirs.at(r.kind);
    // This job's reasons only: a content-addressed scan or a ball's images another job holds
    // stay held for it.
    if (absl::Status s = ReleaseHold(dir, r.name, JobReasonPrefix(job.id)); !s.ok()) {
      return s;
    }
    out.push_back({r.kind, r.name,
                   Exists(absl::StrCat(dir, "/", r.name)) ||
                       Exists(absl::StrCat(dir, "/", r.name, ".json"))});
  }
  return out;
}

std::string ReleasedArtifactsJson(const std::vector<ReleasedArtifact>& released) {
  nlohmann::json list = nlohmann::json::array();
  for (const ReleasedArtifact& r : released) {
    list.push_back({{"kind", r.kind}, {"name", r.name}, {"present", r.present}});
  }
  return list.dump();
}

std::string ReleasedArtifactsText(const std::vector<ReleasedArtifact>& released) {
  if (released.empty()) return "no artifacts held";
  std::string out;
  for (const ReleasedArtifact& r : released) {
    absl::StrAppend(&out, out.empty() ? "" : ", ", r.kind, "/", r.name,
                    r.present ? "" : " (already removed)");
  }
  return out;
}

HoldingJobStore::HoldingJobStore(std::unique_ptr<JobStore> inner, HoldDirs dirs,
                                 std::function<void(absl::string_view line)> log)
    : ForwardingJobStore(std::move(inner)), dirs_(std::move(dirs)), log_(std::move(log)) {}

void HoldingJobStore::Hold(const Job& job) {
  if (dirs_.empty()) return;
  std::lock_guard<std::mutex> lock(mu_);
  absl::Status s;
  const char* what = "hold its artifacts";
  if (HoldsArtifacts(job.state)) {
    s = HoldJobArtifacts(dirs_, inner(), job);
  } else if (HoldsInUse(job.state)) {
    s = HoldJobArtifactsInUse(dirs_, inner(), job);
    what = "hold its artifacts in use";
  } else if (job.state == JobState::kPassed || job.state == JobState::kCancelled) {
    s = ReleaseJobArtifactsInUse(dirs_, inner(), job);
    what = "release its in-use holds";
  }
  if (!s.ok() && log_) {
    log_(absl::StrCat("job ", job.id, ": cannot ", what, " (", JobStateName(job.state),
                      "): ", s.message()));
  }
}

absl::StatusOr<Job> HoldingJobStore::Transition(const TransitionRequest& request) {
  absl::StatusOr<Job> j = inner().Transition(request);
  if (j.ok() && !request.note) Hold(*j);
  return j;
}

absl::StatusOr<std::vector<Job>> HoldingJobStore::RecoverOnStart() {
  absl::StatusOr<std::vector<Job>> resume = inner().RecoverOnStart();
  if (!resume.ok() || dirs_.empty()) return resume;
  // Every IN_DOUBT job, the ones just found EXECUTING and those left from before.
  JobFilter f;
  f.state = JobState::kInDoubt;
  f.page_size = 1000;
  for (;;) {
    absl::StatusOr<JobPage> page = inner().ListJobs(f);
    if (!page.ok()) {
      if (log_) log_(absl::StrCat("cannot list IN_DOUBT jobs to hold: ", page.status().message()));
      break;
    }
    for (const Job& j : page->jobs) Hold(j);
    if (page->next_page_token.empty()) break;
    f.page_token = page->next_page_token;
  }
  absl::StatusOr<int> stale = ReleaseStaleInUseHolds(dirs_, inner());
  if (!stale.ok() && log_) {
    log_(absl::StrCat("cannot release stale in-use holds: ", stale.status().message()));
  } else if (stale.ok() && *stale > 0 && log_) {
    log_(absl::StrCat("released ", *stale, " in-use holds of jobs that ended before this start"));
  }
  return resume;
}

}  // namespace inkcell::job
