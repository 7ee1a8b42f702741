#include "services/planning/core/hand_eye.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "Eigen/Eigenvalues"
#include "Eigen/Geometry"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/file_util.h"
#include "common/status_macros.h"

namespace inkcell::planning {
namespace {

constexpr const char* kColumns[6] = {"x_s", "y_s", "z_s", "x_w", "y_w", "z_w"};
constexpr std::size_t kMaxCsvBytes = std::size_t{64} << 20;
// Second singular value of the centred points below this fraction of the first ⇒ collinear.
constexpr double kCollinearRatio = 1e-3;
// RMS spread below this (mm) ⇒ all points coincide.
constexpr double kCoincidentMm = 1e-6;
// Median of the length of a 3-D standard normal vector (χ distribution, 3 degrees of freedom).
constexpr double kChi3Median = 1.5381722;

std::string FormatVector(const Eigen::Vector3d& v) {
  return absl::StrCat("(", v.x(), ", ", v.y(), ", ", v.z(), ")");
}

// OK when the points are spread in at least two directions; otherwise the degenerate error.
absl::Status CheckSpread(const std::vector<Eigen::Vector3d>& pts, const char* frame) {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : pts) centre += p;
  centre /= static_cast<double>(pts.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : pts) scatter += (p - centre) * (p - centre).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter, Eigen::EigenvaluesOnly);
  // Singular values of the centred point matrix, descending.
  const Eigen::Vector3d ev = eig.eigenvalues().cwiseMax(0.0);
  const double s1 = std::sqrt(ev(2)), s2 = std::sqrt(ev(1)), s3 = std::sqrt(ev(0));
  const double rms_spread = s1 / std::sqrt(static_cast<double>(pts.size()));
  if (rms_spread < kCoincidentMm || s2 < kCollinearRatio * s1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "degenerate (collinear) calibration points: in frame ", frame, " the ", pts.size(),
        " centred points have singular values (", s1, ", ", s2, ", ", s3,
        ") mm; they must not all lie on one line (second value ≥ ", kCollinearRatio, " × first)"));
  }
  return absl::OkStatus();
}

absl::Status CheckSubset(const std::vector<PointPair>& pairs, const std::vector<int>& idx) {
  std::vector<Eigen::Vector3d> s, w;
  s.reserve(idx.size());
  w.reserve(idx.size());
  for (int i : idx) {
    s.push_back(pairs[i].p_s);
    w.push_back(pairs[i].p_w);
  }
  INKCELL_RETURN_IF_ERROR(CheckSpread(s, "S (scanner)"));
  return CheckSpread(w, "W (robot base)");
}

// Least-squares rigid transform W ← S over the pairs `idx`: Umeyama without scaling (Kabsch),
// always a proper rotation.
Eigen::Isometry3d Kabsch(const std::vector<PointPair>& pairs, const std::vector<int>& idx) {
  Eigen::Matrix3Xd s(3, idx.size()), w(3, idx.size());
  for (std::size_t k = 0; k < idx.size(); ++k) {
    s.col(static_cast<Eigen::Index>(k)) = pairs[idx[k]].p_s;
    w.col(static_cast<Eigen::Index>(k)) = pairs[idx[k]].p_w;
  }
  return Eigen::Isometry3d(Eigen::umeyama(s, w, /*with_scaling=*/false));
}

double Residual(const Eigen::Isometry3d& t, const PointPair& p) {
  return (t * p.p_s - p.p_w).norm();
}

double Median(std::vector<double> v) {
  const std::size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  double m = v[mid];
  if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + mid));
  return m;
}

}  // namespace

absl::StatusOr<std::vector<PointPair>> ParsePointPairsCsv(absl::string_view text,
                                                          absl::string_view name_hint) {
  const std::string name = name_hint.empty() ? std::string("point pairs") : std::string(name_hint);
  const std::string expected_header = absl::StrJoin(kColumns, ",");
  if (absl::StartsWith(text, "\xEF\xBB\xBF")) text.remove_prefix(3);  // UTF-8 byte-order mark
  std::vector<PointPair> pairs;
  bool have_header = false;
  int line_number = 0;
  for (absl::string_view raw : absl::StrSplit(text, '\n')) {
    ++line_number;
    absl::string_view line = raw;
    if (const std::size_t hash = line.find('#'); hash != absl::string_view::npos) {
      line = line.substr(0, hash);
    }
    line = absl::StripAsciiWhitespace(line);
    if (line.empty()) continue;
    const std::vector<absl::string_view> fields = absl::StrSplit(line, ',');
    const std::string where = absl::StrCat(name, ":", line_number);
    if (!have_header) {
      if (fields.size() != 6) {
        return absl::InvalidArgumentError(
            absl::StrCat(where, ": expected the header '", expected_header, "', got '", line, "'"));
      }
      for (int c = 0; c < 6; ++c) {
        const absl::string_view f = absl::StripAsciiWhitespace(fields[c]);
        if (f != kColumns[c]) {
          return absl::InvalidArgumentError(
              absl::StrCat(where, ": header column ", c + 1, " is '", f, "', expected '",
                           kColumns[c], "' (header must be '", expected_header, "')"));
        }
      }
      have_header = true;
      continue;
    }
    if (fields.size() != 6) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": expected 6 columns (", expected_header, "), got ", fields.size()));
    }
    double v[6];
    for (int c = 0; c < 6; ++c) {
      const absl::string_view f = absl::StripAsciiWhitespace(fields[c]);
      if (!absl::SimpleAtod(f, &v[c])) {
        return absl::InvalidArgumentError(absl::StrCat(where, ", column ", c + 1, " (", kColumns[c],
                                                       "): '", f, "' is not a number"));
      }
      if (!std::isfinite(v[c])) {
        return absl::InvalidArgumentError(absl::StrCat(where, ", column ", c + 1, " (", kColumns[c],
                                                       "): '", f, "' is not finite"));
      }
    }
    pairs.push_back({Eigen::Vector3d(v[0], v[1], v[2]), Eigen::Vector3d(v[3], v[4], v[5])});
  }
  if (!have_header) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": no header line '", expected_header, "' (empty file?)"));
  }
  if (pairs.size() < 3) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": need at least 3 point pairs, got ", pairs.size()));
  }
  return pairs;
}

absl::StatusOr<std::vector<PointPair>> ReadPointPairsCsv(const std::string& path) {
  INKCELL_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path, kMaxCsvBytes));
  return ParsePointPairsCsv(text, path);
}

absl::Status HandEyeOptions::Validate() const {
  if (!std::isfinite(outlier_floor_mm) || outlier_floor_mm < 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "HandEyeOptions.outlier_floor_mm must be finite and >= 0, got ", outlier_floor_mm));
  }
  if (!std::isfinite(outlier_sigmas) || outlier_sigmas <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("HandEyeOptions.outlier_sigmas must be finite and > 0, got ", outlier_sigmas));
  }
  return absl::OkStatus();
}

absl::StatusOr<HandEyeResult> CalibrateHandEye(const std::vector<PointPair>& pairs,
                                               const HandEyeOptions& options) {
  INKCELL_RETURN_IF_ERROR(options.Validate());
  if (pairs.size() < 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("hand-eye calibration needs at least 3 point pairs, got ", pairs.size()));
  }
  if (pairs.size() > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
    return absl::InvalidArgumentError("hand-eye calibration: too many point pairs");
  }
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    if (!pairs[i].p_s.allFinite() || !pairs[i].p_w.allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "hand-eye calibration: pair ", i, " is not finite: p_s = ", FormatVector(pairs[i].p_s),
          ", p_w = ", FormatVector(pairs[i].p_w)));
    }
  }
  std::vector<int> kept(pairs.size());
  for (std::size_t i = 0; i < pairs.size(); ++i) kept[i] = static_cast<int>(i);
  INKCELL_RETURN_IF_ERROR(CheckSubset(pairs, kept));

  std::vector<int> rejected;
  std::vector<int> others;
  std::vector<double> other_residuals;
  while (kept.size() >= 4) {
    int worst = -1;
    double worst_score = 1.0;
    for (std::size_t k = 0; k < kept.size(); ++k) {
      others.clear();
      for (std::size_t j = 0; j < kept.size(); ++j) {
        if (j != k) others.push_back(kept[j]);
      }
      if (!CheckSubset(pairs, others).ok()) continue;  // cannot do without this pair
      const Eigen::Isometry3d t = Kabsch(pairs, others);
      const double r = Residual(t, pairs[kept[k]]);
      other_residuals.clear();
      for (int j : others) other_residuals.push_back(Residual(t, pairs[j]));
      // Fitted residuals are smaller than the noise: 3·n numbers, 6 fitted parameters.
      const double n = static_cast<double>(others.size());
      const double sigma = Median(other_residuals) / kChi3Median * std::sqrt(3 * n / (3 * n - 6));
      const double threshold = std::max(options.outlier_floor_mm, options.outlier_sigmas * sigma);
      const double score =
          threshold > 0 ? r / threshold : (r > 0 ? std::numeric_limits<double>::infinity() : 0);
      if (score > worst_score) {
        worst_score = score;
        worst = static_cast<int>(k);
      }
    }
    if (worst < 0) break;
    rejected.push_back(kept[worst]);
    kept.erase(kept.begin() + worst);
  }

  HandEyeResult result;
  result.T_W_S = Kabsch(pairs, kept);
  result.residual_mm.reserve(pairs.size());
  for (const PointPair& p : pairs) result.residual_mm.push_back(Residual(result.T_W_S, p));
  double sum = 0;
  for (int i : kept) sum += result.residual_mm[i] * result.residual_mm[i];
  result.rms_mm = std::sqrt(sum / static_cast<double>(kept.size()));
  std::sort(rejected.begin(), rejected.end());
  result.rejected = std::move(rejected);
  return result;
}

}  // namespace inkcell::planning
