#include "common/rpc/log.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <mutex>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "nlohmann/json.hpp"

namespace inkcell::rpc {
namespace {

struct LogState {
  std::mutex mu;
  std::string service;
  LogLevel level = LogLevel::kInfo;
  LogFormat format = LogFormat::kText;
  std::function<void(absl::string_view)> sink;
};

LogState& State() {
  static LogState* state = new LogState();  // never destroyed: logging works during exit
  return *state;
}

const char* LevelName(LogLevel level) {
  switch (level) {
    case LogLevel::kDebug:
      return "debug";
    case LogLevel::kInfo:
      return "info";
    case LogLevel::kWarning:
      return "warning";
    case LogLevel::kError:
      return "error";
  }
  return "info";
}

std::string NowUtc() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t secs = std::chrono::system_clock::to_time_t(now);
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  gmtime_r(&secs, &tm);
  return absl::StrFormat("%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1,
                         tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms));
}

// One line of words: control characters (newlines too) become '?'.
void AppendOneLine(std::string* out, absl::string_view text) {
  for (char c : text) {
    const auto u = static_cast<unsigned char>(c);
    out->push_back(u < 0x20 || u == 0x7f ? '?' : c);
  }
}

std::string TextLine(LogLevel level, absl::string_view message, const LogFields& f,
                     const std::string& service) {
  std::string line = absl::StrFormat("%s %-5s ", NowUtc(), LevelName(level));
  if (!f.ball_id.empty() || !f.job_id.empty()) {
    if (!f.ball_id.empty()) {
      line += "ball ";
      AppendOneLine(&line, f.ball_id);
    }
    if (!f.job_id.empty()) {
      line += f.ball_id.empty() ? "job " : ", job ";
      AppendOneLine(&line, f.job_id);
    }
    line += ": ";
  }
  AppendOneLine(&line, message);
  if (!f.detail.empty()) {
    line += ": ";
    AppendOneLine(&line, f.detail);
  }
  std::string rest;
  for (absl::string_view part : {absl::string_view(service), f.method, f.code}) {
    if (part.empty()) continue;
    if (!rest.empty()) rest += ' ';
    AppendOneLine(&rest, part);
  }
  if (f.ms) absl::StrAppend(&rest, rest.empty() ? "" : " ", std::round(*f.ms * 10) / 10, " ms");
  if (!rest.empty()) absl::StrAppend(&line, " [", rest, "]");
  return line + "\n";
}

}  // namespace

absl::StatusOr<LogFormat> ParseLogFormat(absl::string_view name) {
  if (name == "text") return LogFormat::kText;
  if (name == "json") return LogFormat::kJson;
  return absl::InvalidArgumentError(
      absl::StrCat("--log-format: '", name.substr(0, 40), "' is not text or json"));
}

void SetLogFormat(LogFormat format) {
  std::lock_guard<std::mutex> lock(State().mu);
  State().format = format;
}

void SetLogService(std::string service) {
  std::lock_guard<std::mutex> lock(State().mu);
  State().service = std::move(service);
}

void SetLogLevel(LogLevel level) {
  std::lock_guard<std::mutex> lock(State().mu);
  State().level = level;
}

void SetLogSink(std::function<void(absl::string_view line)> sink) {
  std::lock_guard<std::mutex> lock(State().mu);
  State().sink = std::move(sink);
}

std::string FormatLogLine(LogLevel level, absl::string_view message, const LogFields& fields) {
  std::string service;
  LogFormat format;
  {
    std::lock_guard<std::mutex> lock(State().mu);
    service = State().service;
    format = State().format;
  }
  if (format == LogFormat::kText) return TextLine(level, message, fields, service);
  // ordered_json keeps the field order stable for people reading the log.
  nlohmann::ordered_json j;
  j["time"] = NowUtc();
  j["level"] = LevelName(level);
  auto put = [&j](const char* key, absl::string_view v) {
    if (!v.empty()) j[key] = std::string(v);
  };
  put("service", service);
  put("method", fields.method);
  put("job_id", fields.job_id);
  put("ball_id", fields.ball_id);
  put("code", fields.code);
  if (fields.ms) j["ms"] = std::round(*fields.ms * 1000) / 1000;
  j["msg"] = std::string(message);
  put("detail", fields.detail);
  // Replace invalid UTF-8 instead of throwing: a log line must never take the daemon down.
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

void Log(LogLevel level, absl::string_view message, const LogFields& fields) {
  LogState& s = State();
  {
    std::lock_guard<std::mutex> lock(s.mu);
    if (level < s.level) return;
  }
  const std::string line = FormatLogLine(level, message, fields);
  std::lock_guard<std::mutex> lock(s.mu);
  if (s.sink) {
    s.sink(line);
    return;
  }
  const char* p = line.data();
  std::size_t left = line.size();
  while (left > 0) {
    const ssize_t n = ::write(STDERR_FILENO, p, left);
    if (n <= 0) break;
    p += n;
    left -= static_cast<std::size_t>(n);
  }
}

}  // namespace inkcell::rpc
