// Retention: how long a daemon keeps the artifacts it wrote, and the janitor that removes the
// rest without ever taking one that is still needed.
//
// Each artifact kind lives in one directory (the scan service's DIR/uploads and DIR/scans, the
// planning service's DIR/plans, the motion service's DIR/trajectories and DIR/executions). An
// artifact is one entry of it: a directory, or the files sharing a stem (uploads/<key>.bin and
// <key>.json). Names starting with '.' (temporary files, holds) are never artifacts.
//
// A policy per kind keeps the newest `keep_last` artifacts, those younger than `max_age_s`, and
// the newest ones within `max_bytes`; an artifact outside any limit that is set is removed
// unless it is
//   - leased: modified (written or touched by a reader, see TouchArtifact) less than `lease_s`
//     ago — a running job's artifacts are always that fresh, so the janitor never takes one;
//   - held: DIR/.holds/<name> exists (HoldArtifact). The job service holds what a job still
//     needs while it runs (released when it PASSES or is cancelled), and the artifacts of
//     REJECTED, FAILED and IN_DOUBT jobs until an operator releases them (ReleaseArtifact).
//     The lease alone does not protect a running job: a job can wait longer than its lease
//     (lease_hours=0, or a ball left planned over a weekend).
// Removal is atomic for readers: a directory is first renamed to a ".tmp-" name (readers skip
// those, atomic_dir.h), a file group loses its record file first (the record's presence is what
// makes it whole). Every removal is logged through the janitor's log function.
//
//   INKCELL_ASSIGN_OR_RETURN(RetentionPolicies p, ParseRetention("scans:last=500,days=7;"
//                                                                "uploads:bytes=20G"));
//   Janitor janitor({{.kind = "scans", .dir = data + "/scans"},
//                    {.kind = "uploads", .dir = data + "/uploads", .record_suffix = ".json"}},
//                   p, [](absl::string_view line) { Log(kInfo, line); });
//   JanitorReport r = janitor.RunOnce(absl::Now());   // r.kinds[i].bytes_held, r.removed
//
// Times in seconds, sizes in bytes.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"

namespace inkcell {

struct RetentionPolicy {
  std::int64_t keep_last = 0;   ///< newest artifacts always kept by count; 0 = no count limit
  double max_age_s = 0;         ///< older ones removed; 0 = no age limit
  std::uint64_t max_bytes = 0;  ///< newest ones within this total kept; 0 = no size limit
  double lease_s = 6 * 3600.0;  ///< younger than this is never removed (in use)
  /// True when no limit is set: everything is kept.
  bool keeps_everything() const { return keep_last == 0 && max_age_s == 0 && max_bytes == 0; }
  /// INVALID_ARGUMENT naming the field for a negative count or a negative / non-finite time.
  absl::Status Validate() const;
};

/// Kind name → policy. A kind not in the map keeps everything.
using RetentionPolicies = std::map<std::string, RetentionPolicy>;

/// Parses "KIND:KEY=VALUE,...;KIND:..." with keys last (count), days, hours, bytes (with K, M,
/// G, T suffixes, powers of 1024) and lease_hours. "" = no policy. INVALID_ARGUMENT naming
/// --retention and the part that is wrong.
absl::StatusOr<RetentionPolicies> ParseRetention(absl::string_view spec);

/// One kind of artifact a janitor looks after.
struct ArtifactKind {
  std::string kind;  ///< the policy's name ("scans")
  std::string dir;   ///< its directory
  /// For file groups: the file whose presence makes an artifact whole, removed first (".json").
  std::string record_suffix = {};
};

/// Holds. DIR/NAME is held while DIR/.holds/NAME exists; the file holds one reason per line,
/// one per holder ("job j-5 in use", "job j-9 FAILED"), so an artifact two jobs share (a
/// content-addressed scan, the images of a ball inked twice) stays held until the last lets go.
/// Read-modify-write: the callers of one directory's holds are one process (the job service),
/// which serialises them.
///
/// Adds `reason` to the hold of DIR/NAME (creating it; a reason already there is not repeated),
/// first dropping the reasons that start with `replace_prefix` when it is not empty. Atomic.
absl::Status HoldArtifact(const std::string& dir, const std::string& name, absl::string_view reason,
                          absl::string_view replace_prefix = {});
/// Drops the reasons of DIR/NAME's hold that start with `prefix`; the hold goes with its last
/// reason. OK when there was none.
absl::Status ReleaseHold(const std::string& dir, const std::string& name, absl::string_view prefix);
/// Removes the hold whatever its reasons; OK when there was none.
absl::Status ReleaseArtifact(const std::string& dir, const std::string& name);
/// The reasons DIR/NAME is held for, in the order they were added; NOT_FOUND when it is not.
absl::StatusOr<std::vector<std::string>> HoldReasons(const std::string& dir,
                                                     const std::string& name);
/// The names held in DIR, sorted; empty when nothing is (or DIR/.holds does not exist).
absl::StatusOr<std::vector<std::string>> ListHolds(const std::string& dir);
/// Renews the lease of DIR/NAME (its modification time = now), for a reader that uses it: a
/// store that reuses a content-addressed artifact calls it first, so the artifact counts as the
/// newest of its kind again (a janitor that listed it before checks again before removing).
/// NOT_FOUND when there is no such artifact (then the store makes it anew). Renewals and a
/// Janitor's re-check-and-remove exclude each other within the process (each retained directory
/// is renewed and cleaned by the one daemon that owns it): an artifact renewed here is not
/// removed by a janitor that listed it before, however the two interleave.
absl::Status TouchArtifact(const std::string& dir, const std::string& name);

struct KindReport {
  std::string kind;
  std::int64_t artifacts_held = 0;  ///< what is left after the run
  std::uint64_t bytes_held = 0;
  std::int64_t held_by_hold = 0;   ///< outside the policy but held (DIR/.holds)
  std::int64_t held_by_lease = 0;  ///< outside the policy but leased (in use)
};

struct RemovedArtifact {
  std::string kind, name;
  std::uint64_t bytes = 0;
  std::string why;  ///< "count", "age" or "bytes"
};

struct JanitorReport {
  std::vector<KindReport> kinds;
  std::vector<RemovedArtifact> removed;
  std::uint64_t bytes_removed = 0;
  std::vector<std::string> errors;  ///< a directory that could not be listed, a failed removal
};

class Janitor {
 public:
  /// `log` gets one line per removed artifact and one summary line per run that removed any.
  Janitor(std::vector<ArtifactKind> kinds, RetentionPolicies policies,
          std::function<void(absl::string_view line)> log = {});

  /// Applies the policies once, as of `now`. Never throws; what fails is in report.errors.
  JanitorReport RunOnce(absl::Time now) const;

  const std::vector<ArtifactKind>& kinds() const { return kinds_; }

 private:
  std::vector<ArtifactKind> kinds_;
  RetentionPolicies policies_;
  std::function<void(absl::string_view)> log_;
};

/// Runs a Janitor every `period_s` on a thread of its own (the first run at once) until
/// destroyed; the destructor returns within one run. The last report is kept for status pages.
class JanitorLoop {
 public:
  JanitorLoop(Janitor janitor, double period_s);
  ~JanitorLoop();
  JanitorLoop(const JanitorLoop&) = delete;
  JanitorLoop& operator=(const JanitorLoop&) = delete;

  /// The report of the most recent run (empty before the first has ended).
  JanitorReport last() const;
  /// Runs once now, on the caller's thread (between two runs of the loop), and returns it.
  JanitorReport RunNow();

 private:
  void Loop();
  const Janitor janitor_;
  const double period_s_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;
  JanitorReport last_;
  std::mutex run_mu_;  // one run at a time
  std::thread thread_;
};

}  // namespace inkcell
