#include "common/retention_flags.h"

#include <cmath>
#include <string>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

ABSL_FLAG(std::string, retention, "",
          "what the janitor keeps, per artifact kind: 'KIND:last=N,days=D,hours=H,bytes=B,"
          "lease_hours=L;KIND:...' (bytes with K/M/G/T); outside any limit an artifact is "
          "removed unless modified within lease_hours (default 6: in use) or held by an operator "
          "(DIR/.holds/NAME). A kind without a policy is kept whole. Empty: keep everything");
ABSL_FLAG(double, retention_period, 600,
          "seconds between two janitor runs (10..86400); the first runs at start");

namespace inkcell {

void TakeRetentionFlags(CommandLine& cl) { cl.Take(FLAGS_retention).Take(FLAGS_retention_period); }

absl::StatusOr<std::unique_ptr<JanitorLoop>> StartJanitorFromFlags(
    std::vector<ArtifactKind> kinds, std::function<void(absl::string_view line)> log) {
  absl::StatusOr<RetentionPolicies> policies = ParseRetention(absl::GetFlag(FLAGS_retention));
  if (!policies.ok()) return policies.status();
  std::vector<std::string> names;
  for (const ArtifactKind& k : kinds) names.push_back(k.kind);
  for (const auto& [kind, policy] : *policies) {
    if (std::find(names.begin(), names.end(), kind) == names.end()) {
      return absl::InvalidArgumentError(absl::StrCat("--retention: this daemon has no kind '", kind,
                                                     "' (it keeps ", absl::StrJoin(names, ", "),
                                                     ")"));
    }
  }
  const double period = absl::GetFlag(FLAGS_retention_period);
  if (!std::isfinite(period) || period < 10 || period > 86400) {
    return absl::InvalidArgumentError(
        absl::StrCat("--retention-period: ", period, " s is outside 10..86400"));
  }
  return std::make_unique<JanitorLoop>(
      Janitor(std::move(kinds), *std::move(policies), std::move(log)), period);
}

}  // namespace inkcell
