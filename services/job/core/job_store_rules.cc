#include "services/job/core/job_store_rules.h"

#include <chrono>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/client_text.h"
#include "common/ids.h"
#include "common/status_macros.h"
#include "nlohmann/json.hpp"

namespace inkcell::job {

namespace {

constexpr std::size_t kMaxArtifactBytes = std::size_t{64} << 20;

absl::Status CheckKey(const char* field, const std::string& v) {
  if (v.empty() || v.size() > 128) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": must be 1–128 characters, got ", v.size()));
  }
  for (char c : v) {
    if (c < 0x21 || c > 0x7e) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ": '", ClientText(v), "' has a character outside printable ASCII"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

const char* const kInDoubtAfterRestartReason =
    "the job service restarted while this ball was executing: whether it was inked is "
    "unknown; an operator must inspect it and resolve the job";
const char* const kResumableStatesSql = "('REGISTERED','SCANNED','PLANNED','EXECUTED','INSPECTED')";

std::int64_t NowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string NewJobId(std::mt19937_64& rng) {
  const std::uint64_t v = rng() & 0xffffffffffffULL;
  return absl::StrCat("J-", absl::Hex(v, absl::kZeroPad12));
}

absl::Status CheckNewJob(const NewJob& nj) {
  INKCELL_RETURN_IF_ERROR(CheckKey("request_id", nj.request_id));
  // Ids are never paths (common/ids.h): the camera names files after the ball id.
  INKCELL_RETURN_IF_ERROR(ValidateId("ball_id", nj.ball_id));
  INKCELL_RETURN_IF_ERROR(ValidateId("recipe", nj.recipe));
  if (nj.units != "mm" && nj.units != "m" && nj.units != "auto") {
    return absl::InvalidArgumentError(
        absl::StrCat("units: '", ClientText(nj.units), "' is not one of mm, m, auto"));
  }
  if (nj.scan_path.size() > 4096) {
    return absl::InvalidArgumentError("scan_path: longer than 4096 characters");
  }
  return absl::OkStatus();
}

Job JobCreatedFrom(const NewJob& nj) {
  Job j;
  j.request_id = nj.request_id;
  j.ball_id = nj.ball_id;
  j.recipe = nj.recipe;
  j.scan_path = nj.scan_path;
  j.units = nj.units;
  j.state = JobState::kRegistered;
  j.version = 1;
  j.reason = "created";
  j.created_ms = j.updated_ms = NowMs();
  return j;
}

absl::Status CheckSameRequest(const Job& existing, const NewJob& nj) {
  if (existing.ball_id != nj.ball_id || existing.recipe != nj.recipe ||
      existing.scan_path != nj.scan_path || existing.units != nj.units) {
    return absl::AlreadyExistsError(absl::StrCat(
        "request_id: '", nj.request_id, "' was already used for job ", existing.id, " (ball '",
        existing.ball_id, "', recipe '", existing.recipe, "'); a new job needs a new request id"));
  }
  return absl::OkStatus();
}

absl::Status CheckTransitionInput(const TransitionRequest& r) {
  if (!r.metrics_json.empty()) {
    const nlohmann::json patch = nlohmann::json::parse(r.metrics_json, nullptr, false);
    if (patch.is_discarded() || !patch.is_object()) {
      return absl::InvalidArgumentError("metrics_json: not a JSON object");
    }
  }
  for (const Artifact& a : r.artifacts) {
    INKCELL_RETURN_IF_ERROR(CheckKey("artifact kind", a.kind));
    if (a.content.size() > kMaxArtifactBytes) {
      return absl::InvalidArgumentError(
          absl::StrCat("artifact '", a.kind, "': ", a.content.size(), " bytes exceed 64 MiB"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<Job> TransitionedJob(Job cur, const TransitionRequest& r) {
  if (cur.version != r.expected_version) {
    return absl::AbortedError(absl::StrCat("job ", r.job_id, ": version ", cur.version,
                                           ", expected ", r.expected_version,
                                           " (changed meanwhile; read it again)"));
  }
  if (cur.state != r.from) {
    return absl::FailedPreconditionError(absl::StrCat(
        "job ", r.job_id, " is ", JobStateName(cur.state), ", not ", JobStateName(r.from)));
  }
  if (r.note) {
    if (r.to != r.from) {
      return absl::InvalidArgumentError(
          absl::StrCat("job ", r.job_id, ": a note changes no state (", JobStateName(r.from), " → ",
                       JobStateName(r.to), ")"));
    }
  } else if (!IsLegalTransition(r.from, r.to)) {
    return absl::FailedPreconditionError(absl::StrCat("job ", r.job_id, ": ", JobStateName(r.from),
                                                      " → ", JobStateName(r.to),
                                                      " is not a legal transition"));
  }
  cur.metrics_json = MergeMetrics(cur.metrics_json, r.metrics_json);
  cur.state = r.to;
  // A note is an event of its own: the job's reason stays why it is in its state.
  if (!r.note) cur.reason = r.reason;
  cur.updated_ms = NowMs();
  return cur;
}

absl::Status ChangedMeanwhile(const std::string& job_id) {
  return absl::AbortedError(absl::StrCat("job ", job_id, ": changed meanwhile"));
}

std::string MergeMetrics(const std::string& current, const std::string& patch) {
  if (patch.empty()) return current;
  const nlohmann::json p = nlohmann::json::parse(patch, nullptr, false);
  if (p.is_discarded() || !p.is_object()) return current;
  nlohmann::json m = nlohmann::json::parse(current, nullptr, false);
  if (m.is_discarded() || !m.is_object()) m = nlohmann::json::object();
  for (auto& [k, v] : p.items()) m[k] = v;
  return m.dump();
}

absl::Status CheckListFilter(const JobFilter& f, std::int64_t* after_n) {
  if (f.page_size < 1 || f.page_size > 1000) {
    return absl::InvalidArgumentError(
        absl::StrCat("page_size: ", f.page_size, " is outside 1–1000"));
  }
  *after_n = 0;
  if (!f.page_token.empty() &&
      (f.page_token[0] != 'p' || !absl::SimpleAtoi(f.page_token.substr(1), after_n) ||
       *after_n < 0)) {
    return absl::InvalidArgumentError(absl::StrCat("page_token: '", ClientText(f.page_token),
                                                   "' is not a token this service issued"));
  }
  return absl::OkStatus();
}

std::string PageTokenAfter(std::int64_t n) { return absl::StrCat("p", n); }

absl::Status CheckEventsLimit(std::int64_t limit) {
  if (limit < 1 || limit > 100000) {
    return absl::InvalidArgumentError(absl::StrCat("limit: ", limit, " is outside 1–100000"));
  }
  return absl::OkStatus();
}

absl::Status JobNotFound(const std::string& job_id) {
  return absl::NotFoundError(absl::StrCat("job '", job_id, "' does not exist"));
}

absl::Status RequestIdNotFound(const std::string& request_id) {
  return absl::NotFoundError(absl::StrCat("no job was made by request id '", request_id, "'"));
}

absl::Status ArtifactNotFound(const std::string& job_id, const std::string& kind) {
  return absl::NotFoundError(absl::StrCat("job ", job_id, " has no '", kind, "' artifact"));
}

absl::Status RecipeNotFound(const std::string& name) {
  return absl::NotFoundError(absl::StrCat("recipe '", name, "' is not in the store"));
}

AuditRecord BoundedAudit(const AuditRecord& record, const std::string& default_target) {
  AuditRecord a = record;
  for (std::string* f : {&a.identity, &a.role, &a.peer, &a.method, &a.target, &a.code}) {
    *f = ClientText(*f, kMaxAuditFieldBytes);
  }
  a.message = ClientText(a.message, kMaxAuditMessageBytes);
  if (a.target.empty()) a.target = ClientText(default_target, kMaxAuditFieldBytes);
  if (a.code.empty()) a.code = "OK";
  if (a.at_ms == 0) a.at_ms = NowMs();
  return a;
}

absl::Status CheckAuditFilter(const AuditFilter& f) {
  if (f.page_size < 1 || f.page_size > 1000) {
    return absl::InvalidArgumentError(
        absl::StrCat("page_size: ", f.page_size, " is outside 1–1000"));
  }
  if (f.cursor < 0) return absl::InvalidArgumentError(absl::StrCat("cursor: ", f.cursor, " < 0"));
  if (f.since_ms < 0) {
    return absl::InvalidArgumentError(absl::StrCat("since_ms: ", f.since_ms, " < 0"));
  }
  if (f.until_ms < 0) {
    return absl::InvalidArgumentError(absl::StrCat("until_ms: ", f.until_ms, " < 0"));
  }
  if (f.until_ms > 0 && f.until_ms <= f.since_ms) {
    return absl::InvalidArgumentError(
        absl::StrCat("until_ms: ", f.until_ms, " is not after since_ms ", f.since_ms));
  }
  return absl::OkStatus();
}

}  // namespace inkcell::job
