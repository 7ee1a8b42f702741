// The entry points of the point cloud readers: format detection, dispatch to the format's reader
// (cloud_io_ply.cc, cloud_io_pcd.cc, cloud_io_xyz.cc), then the non-finite policy and the count
// checks every reader shares. The writer is cloud_io_write.cc.
#include "common/cloud_io.h"

#include <cmath>
#include <cstdint>
#include <string>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "common/cloud_io_internal.h"
#include "common/file_util.h"

namespace inkcell {
namespace cloud_io_internal {
namespace {

// Whether this thread's parse may quote the file's lines and tokens (CloudReadOptions::
// quote_content). Set for the duration of one ParsePointCloud call, which runs on one thread.
thread_local bool t_quote_content = false;

class QuoteContentScope {
 public:
  explicit QuoteContentScope(bool quote) : saved_(t_quote_content) { t_quote_content = quote; }
  ~QuoteContentScope() { t_quote_content = saved_; }
  QuoteContentScope(const QuoteContentScope&) = delete;
  QuoteContentScope& operator=(const QuoteContentScope&) = delete;

 private:
  bool saved_;
};

}  // namespace

std::string Quote(absl::string_view s) {
  if (!t_quote_content) return absl::StrCat("<", s.size(), " bytes, not shown>");
  constexpr std::size_t kMax = 48;
  std::string out = absl::StrCat("'", absl::CHexEscape(s.substr(0, kMax)), "'");
  if (s.size() > kMax) out += "...";
  return out;
}

absl::Status CheckDeclaredCount(absl::string_view name, absl::string_view what, std::uint64_t count,
                                const CloudReadOptions& options) {
  if (count == 0) return Bad(name, what, " declares 0 points; a cloud needs at least one point");
  if (count > options.max_points) {
    return Bad(name, what, " declares ", count,
               " points, above the limit max_points=", options.max_points);
  }
  return absl::OkStatus();
}

}  // namespace cloud_io_internal

namespace {

using cloud_io_internal::Bad;

absl::Status ApplyNonFinitePolicy(absl::string_view name, const CloudReadOptions& options,
                                  PointCloud* cloud, std::size_t* dropped) {
  *dropped = 0;
  const std::size_t n = cloud->points.size();
  const bool colors = cloud->colors.size() == n;
  const bool labels = cloud->labels.size() == n;
  std::size_t w = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& p = cloud->points[i];
    if (std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z())) {
      if (w != i) {
        cloud->points[w] = p;
        if (colors) cloud->colors[w] = cloud->colors[i];
        if (labels) cloud->labels[w] = cloud->labels[i];
      }
      ++w;
      continue;
    }
    if (options.non_finite == NonFinitePolicy::kReject) {
      return Bad(name, "point ", i, " (0-based) has a non-finite coordinate (x=", p.x(),
                 " y=", p.y(), " z=", p.z(),
                 "); non-finite policy is reject (use drop to skip such points)");
    }
    ++*dropped;
  }
  if (w == 0) {
    return Bad(name, "all ", n, " points have non-finite coordinates; no points left");
  }
  cloud->points.resize(w);
  if (colors) cloud->colors.resize(w);
  if (labels) cloud->labels.resize(w);
  return absl::OkStatus();
}

}  // namespace

absl::string_view CloudFormatName(CloudFormat format) {
  switch (format) {
    case CloudFormat::kAuto:
      return "auto";
    case CloudFormat::kPly:
      return "ply";
    case CloudFormat::kPcd:
      return "pcd";
    case CloudFormat::kXyz:
      return "xyz";
  }
  return "unknown";
}

absl::StatusOr<PointCloud> ParsePointCloud(absl::string_view bytes, const CloudReadOptions& options,
                                           absl::string_view name_hint, CloudReadReport* report) {
  CloudReadReport local;
  CloudReadReport& rep = report ? *report : local;
  rep = CloudReadReport{};
  const std::string name = name_hint.empty() ? std::string("<memory>") : std::string(name_hint);
  if (bytes.empty()) return Bad(name, "file is empty (0 bytes)");
  const cloud_io_internal::QuoteContentScope quote_scope(options.quote_content);

  CloudFormat format = options.format;
  if (format == CloudFormat::kAuto) {
    absl::StatusOr<CloudFormat> detected = cloud_io_internal::DetectFormat(bytes, name_hint, name);
    if (!detected.ok()) return detected.status();
    format = *detected;
  }
  rep.format = format;

  PointCloud cloud;
  absl::Status s;
  switch (format) {
    case CloudFormat::kPly:
      s = cloud_io_internal::ParsePly(bytes, name, options, &cloud, &rep);
      break;
    case CloudFormat::kPcd:
      s = cloud_io_internal::ParsePcd(bytes, name, options, &cloud, &rep);
      break;
    case CloudFormat::kXyz:
      s = cloud_io_internal::ParseXyz(bytes, name, options, &cloud, &rep);
      break;
    case CloudFormat::kAuto:
      return absl::InternalError("format detection returned kAuto");
  }
  if (!s.ok()) return s;
  s = ApplyNonFinitePolicy(name, options, &cloud, &rep.dropped_non_finite);
  if (!s.ok()) return s;
  rep.points = cloud.size();
  return cloud;
}

absl::StatusOr<PointCloud> ReadPointCloud(const std::string& path, const CloudReadOptions& options,
                                          CloudReadReport* report) {
  absl::StatusOr<FileBytes> bytes = ReadFileBytes(path);
  if (!bytes.ok()) return bytes.status();
  return ParsePointCloud(bytes->view(), options, path, report);
}

}  // namespace inkcell
