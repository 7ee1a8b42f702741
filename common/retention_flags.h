// The retention flags a daemon that keeps artifacts takes (--retention, --retention-period) and
// the janitor they start (retention.h). A daemon's main takes them before parsing and starts the
// janitor with its artifact kinds:
//
//   inkcell::TakeRetentionFlags(daemon.command_line());
//   if (std::optional<int> exit = daemon.ParseFlags(argc, argv)) return *exit;
//   auto janitor = inkcell::StartJanitorFromFlags(
//       {{.kind = "plans", .dir = data_dir + "/plans"}},
//       [](absl::string_view line) { rpc::Log(rpc::LogLevel::kInfo, line); });
//   if (!janitor.ok()) return daemon.Fail(janitor.status());   // a bad --retention: exit 2
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/command_line.h"
#include "common/retention.h"

namespace inkcell {

/// Adds --retention and --retention-period to `cl`.
void TakeRetentionFlags(CommandLine& cl);

/// Parses --retention (INVALID_ARGUMENT naming it, also for a kind the daemon does not have,
/// listing the ones it has) and starts a JanitorLoop over `kinds` every --retention-period
/// seconds. With no policy for any kind, a loop that only measures (nothing is removed).
absl::StatusOr<std::unique_ptr<JanitorLoop>> StartJanitorFromFlags(
    std::vector<ArtifactKind> kinds, std::function<void(absl::string_view line)> log);

}  // namespace inkcell
