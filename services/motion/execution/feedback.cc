#include "services/motion/execution/feedback.h"

#include <cmath>
#include <filesystem>

#include "absl/functional/function_ref.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "common/file_util.h"
#include "common/status_macros.h"

namespace inkcell::motion_exec {
namespace {

using ethercat::ExecutionResult;
using ethercat::FeedbackRow;
using ethercat::RowPhase;
using ethercat::RowPhaseName;
using motion::kAxes;

constexpr int kColumns = 1 + kAxes + 1 + kAxes + 2;  // t, q, valve, targets, wkc, status

std::string SchemaLine() { return absl::StrCat("# ", kFeedbackSchema); }

absl::Status LineError(absl::string_view name, std::size_t line, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(name, ":", line, ": ", what));
}

bool PhaseFromName(absl::string_view s, RowPhase* out) {
  for (RowPhase p :
       {RowPhase::kMove, RowPhase::kRun, RowPhase::kSettle, RowPhase::kStop, RowPhase::kDisable}) {
    if (s == RowPhaseName(p)) {
      *out = p;
      return true;
    }
  }
  return false;
}

}  // namespace

std::string FeedbackCsvHeader() {
  std::string h = "t";
  for (int j = 1; j <= kAxes; ++j) absl::StrAppend(&h, ",q", j);
  h += ",valve";
  for (int j = 1; j <= kAxes; ++j) absl::StrAppend(&h, ",target_q", j);
  return h + ",wkc,status";
}

std::uint64_t FeedbackCsvBytesBound(std::uint64_t rows) {
  // t "%.6f" < 10^6 s: 14; q and target "%.9f" with |q| < 1000: 14 each, 2·kAxes of them; valve,
  // wkc (≤ 65535) and the longest status ("disable"), a comma before each field but the first.
  constexpr std::uint64_t kRowBound = 14 + 2 * kAxes * 15 + 2 + 6 + 8 + 1;
  const std::uint64_t header = SchemaLine().size() + FeedbackCsvHeader().size() + 2;
  return header + rows * kRowBound;
}

namespace {

// Formats the record a buffer at a time and hands each full buffer to `sink`, so a writer holds
// at most one buffer of text, whatever the record's length.
absl::Status FormatFeedbackCsv(const ExecutionResult& result,
                               absl::FunctionRef<absl::Status(absl::string_view)> sink) {
  constexpr std::size_t kFlushBytes = 64 << 10;
  std::string out = absl::StrCat(SchemaLine(), "\n", FeedbackCsvHeader(), "\n");
  out.reserve(kFlushBytes + 512);  // a row is < 256 bytes (FeedbackCsvBytesBound)
  for (const FeedbackRow& r : result.feedback) {
    absl::StrAppendFormat(&out, "%.6f", r.t);
    for (double q : r.q) absl::StrAppendFormat(&out, ",%.9f", q);
    absl::StrAppend(&out, ",", r.valve ? 1 : 0);
    for (double q : r.target) absl::StrAppendFormat(&out, ",%.9f", q);
    absl::StrAppend(&out, ",", r.wkc, ",", RowPhaseName(r.phase), "\n");
    if (out.size() >= kFlushBytes) {
      INKCELL_RETURN_IF_ERROR(sink(out));
      out.clear();
    }
  }
  return out.empty() ? absl::OkStatus() : sink(out);
}

}  // namespace

std::string FeedbackCsvText(const ExecutionResult& result) {
  std::string text;
  (void)FormatFeedbackCsv(result, [&](absl::string_view chunk) {
    text.append(chunk.data(), chunk.size());
    return absl::OkStatus();
  });  // this sink never fails
  return text;
}

absl::Status WriteFeedbackCsv(ReservedFile& file, const ExecutionResult& result) {
  INKCELL_RETURN_IF_ERROR(
      FormatFeedbackCsv(result, [&](absl::string_view chunk) { return file.Append(chunk); }));
  return file.Commit();
}

absl::Status WriteFeedbackCsv(const std::string& path, const ExecutionResult& result) {
  const std::filesystem::path p(path);
  if (!p.has_filename()) {
    return absl::InvalidArgumentError(absl::StrCat("'", path, "' names no file"));
  }
  const std::string dir = p.has_parent_path() ? p.parent_path().string() : ".";
  // Nothing reserved: the CLI's record has no run to refuse, only a write that may fail.
  INKCELL_ASSIGN_OR_RETURN(ReservedFile file, ReservedFile::Create(dir, p.filename().string(), 0));
  return WriteFeedbackCsv(file, result);
}

bool LooksLikeFeedbackCsv(absl::string_view text) {
  absl::ConsumePrefix(&text, "\xEF\xBB\xBF");
  return absl::StartsWith(text, "# inkcell.feedback/") ||
         absl::StartsWith(text, absl::StrCat(FeedbackCsvHeader(), "\n")) ||
         absl::StartsWith(text, absl::StrCat(FeedbackCsvHeader(), "\r\n"));
}

absl::StatusOr<FeedbackRecord> ParseFeedbackCsv(absl::string_view text, absl::string_view name) {
  absl::ConsumePrefix(&text, "\xEF\xBB\xBF");
  std::vector<absl::string_view> lines = absl::StrSplit(text, '\n');
  for (absl::string_view& l : lines) absl::ConsumeSuffix(&l, "\r");
  while (!lines.empty() && lines.back().empty()) lines.pop_back();
  FeedbackRecord record;
  std::size_t li = 0;
  if (li < lines.size() && absl::StartsWith(lines[li], "#")) {
    if (lines[li] != SchemaLine()) {
      return LineError(name, 1,
                       absl::StrCat("schema line '", lines[li].substr(0, 60),
                                    "'; this build reads '", SchemaLine(), "'"));
    }
    ++li;
  } else {
    record.schema_inferred = true;
  }
  if (li >= lines.size() || lines[li] != FeedbackCsvHeader()) {
    return LineError(name, li + 1,
                     absl::StrCat("header must be '", FeedbackCsvHeader(), "', got '",
                                  li < lines.size() ? lines[li].substr(0, 200) : "", "'"));
  }
  const std::vector<std::string> columns = absl::StrSplit(FeedbackCsvHeader(), ',');
  for (++li; li < lines.size(); ++li) {
    const std::size_t line = li + 1;
    const std::vector<absl::string_view> f = absl::StrSplit(lines[li], ',');
    if (f.size() != kColumns) {
      return LineError(name, line, absl::StrCat("row has ", f.size(), " columns, need ", kColumns));
    }
    FeedbackRow r;
    double v[kColumns - 1];
    for (int c = 0; c < kColumns - 1; ++c) {
      if (!absl::SimpleAtod(absl::StripAsciiWhitespace(f[c]), &v[c]) || !std::isfinite(v[c])) {
        return LineError(name, line,
                         absl::StrCat("column ", c + 1, " (", columns[c], "): '",
                                      f[c].substr(0, 40), "' is not a finite number"));
      }
    }
    r.t = v[0];
    for (int j = 0; j < kAxes; ++j) {
      r.q[j] = v[1 + j];
      r.target[j] = v[2 + kAxes + j];
    }
    if (v[1 + kAxes] != 0 && v[1 + kAxes] != 1) {
      return LineError(
          name, line,
          absl::StrCat("column ", 2 + kAxes, " (valve): ", v[1 + kAxes], " is not 0 or 1"));
    }
    r.valve = v[1 + kAxes] == 1;
    const double wkc = v[kColumns - 2];
    if (!(wkc >= 0 && wkc <= 65535 && wkc == std::floor(wkc))) {
      return LineError(name, line,
                       absl::StrCat("column ", kColumns - 1, " (wkc): ", wkc,
                                    " is not a working counter (0..65535)"));
    }
    r.wkc = static_cast<std::uint16_t>(wkc);
    const absl::string_view status = absl::StripAsciiWhitespace(f[kColumns - 1]);
    if (!PhaseFromName(status, &r.phase)) {
      return LineError(name, line,
                       absl::StrCat("column ", kColumns, " (status): '", status.substr(0, 40),
                                    "' is not move, run, settle, stop or disable"));
    }
    if (!record.rows.empty() && !(r.t > record.rows.back().t)) {
      return LineError(name, line, absl::StrCat("time ", r.t, " s does not increase"));
    }
    record.rows.push_back(r);
  }
  return record;
}

absl::StatusOr<FeedbackRecord> ReadFeedbackCsv(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFileToString(path, std::size_t{2} << 30);
  if (!text.ok()) return text.status();
  return ParseFeedbackCsv(*text, path);
}

}  // namespace inkcell::motion_exec
