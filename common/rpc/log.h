// Logs for the daemons: one line per event on stderr, written with a single write(2) so lines
// from concurrent threads never interleave. Our own (Debian's Abseil 20220623 has no absl/log;
// no glog/spdlog dependency). Two formats (SetLogFormat; the daemons' --log-format):
//
//   inkcell::rpc::SetLogService("inkcell-scand");
//   inkcell::rpc::Log(inkcell::rpc::LogLevel::kInfo, "scan processed",
//                     {.method = "ProcessScan", .ball_id = "ball-7", .code = "OK", .ms = 812.5});
//   // text (the default), for people — the ball first, then what happened, then the rest:
//   // 2024-05-01T10:00:00.123Z info  ball ball-7: scan processed [inkcell-scand ProcessScan OK
//   //   812.5 ms]
//   // json, for machines:
//   // {"time":"2024-05-01T10:00:00.123Z","level":"info","service":"inkcell-scand",
//   //  "method":"ProcessScan","ball_id":"ball-7","code":"OK","ms":812.5,"msg":"scan processed"}
//
// Empty fields are left out; a text line replaces control characters with '?' so it stays one
// line. Never call this from a hard real-time thread (it takes a mutex).
//
// Stderr only, never a file: whatever collects stderr bounds the logs — Docker/podman's
// json-file driver with max-size/max-file (deploy/compose.yaml sets 10 MB × 5 per service), the
// kubelet's containerLogMaxSize/containerLogMaxFiles, journald's SystemMaxUse under systemd. A
// daemon needs no rotation of its own and never reopens anything (tests/log_bounds_test.sh).
#pragma once

#include <functional>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace inkcell::rpc {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3 };
enum class LogFormat { kText, kJson };

/// "text" or "json"; INVALID_ARGUMENT naming --log-format otherwise.
absl::StatusOr<LogFormat> ParseLogFormat(absl::string_view name);

/// Optional per-line fields. `code` is a status code name ("OK", "INVALID_ARGUMENT"); `ms` is
/// the call's duration in milliseconds.
struct LogFields {
  absl::string_view method = {};
  absl::string_view job_id = {};
  absl::string_view ball_id = {};
  absl::string_view code = {};
  std::optional<double> ms = {};
  absl::string_view detail = {};  ///< free text beyond the message (e.g. the error message)
};

/// The "service" field of every line (default: empty, left out). Call once at start-up.
void SetLogService(std::string service);
/// Lines below `level` are dropped (default kInfo).
void SetLogLevel(LogLevel level);
/// The format of every line from now on (default kText).
void SetLogFormat(LogFormat format);
/// Replaces the sink (default: stderr). Gets every line including its '\n'. For tests; pass
/// nullptr to restore stderr.
void SetLogSink(std::function<void(absl::string_view line)> sink);

/// Formats one line (without writing it). `time` is the current UTC time.
std::string FormatLogLine(LogLevel level, absl::string_view message, const LogFields& fields);
/// Writes one line.
void Log(LogLevel level, absl::string_view message, const LogFields& fields = {});

}  // namespace inkcell::rpc
