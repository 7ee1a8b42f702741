// XYZ text reader: one point a line (x y z first, blanks or commas between, more columns
// ignored), '#' comments and blank lines skipped.
#include <algorithm>
#include <cstdint>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "common/cloud_io_internal.h"

namespace inkcell::cloud_io_internal {

absl::Status ParseXyz(absl::string_view bytes, absl::string_view name,
                      const CloudReadOptions& options, PointCloud* cloud, CloudReadReport* report) {
  report->encoding = "ascii";
  std::size_t start = 0;
  if (absl::StartsWith(bytes, "\xEF\xBB\xBF")) start = 3;  // UTF-8 BOM from spreadsheet exports
  const std::size_t lines =
      static_cast<std::size_t>(std::count(bytes.begin(), bytes.end(), '\n')) + 1;
  cloud->points.reserve(std::min(lines, options.max_points));
  LineCursor cur(bytes, start, 0);
  absl::string_view line;
  while (cur.Next(&line)) {
    const absl::string_view s = absl::StripLeadingAsciiWhitespace(line);
    if (s.empty() || s[0] == '#') continue;
    const std::int64_t ln = cur.line_number();
    if (cloud->points.size() == options.max_points) {
      return Bad(name, "XYZ has more than max_points=", options.max_points, " points (line ", ln,
                 ")");
    }
    Tokenizer tok(s, /*commas=*/true);
    absl::string_view t[3];
    int cols = 0;
    while (cols < 3 && tok.Next(&t[cols])) ++cols;
    if (cols < 3) {
      return Bad(name, "XYZ line ", ln, " has ", cols, " column", cols == 1 ? "" : "s",
                 ", need at least 3 (x y z): ", Quote(line));
    }
    float xyz[3];
    for (int c = 0; c < 3; ++c) {
      if (!ParseReal<float>(t[c], &xyz[c])) {
        return Bad(name, "XYZ line ", ln, " column ", c + 1, " (",
                   absl::string_view("xyz").substr(c, 1), ") is not a number: ", Quote(t[c]));
      }
    }
    cloud->points.emplace_back(xyz[0], xyz[1], xyz[2]);
  }
  report->declared_points = cloud->points.size();
  if (cloud->points.empty()) {
    return Bad(name, "XYZ has no points (", cur.line_number(),
               " lines, all blank or '#' comments)");
  }
  return absl::OkStatus();
}

}  // namespace inkcell::cloud_io_internal
