#include "services/planning/core/slicer.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "absl/strings/str_cat.h"

namespace inkcell::planning {
namespace {

class ConicalSlicer final : public Slicer {
 public:
  explicit ConicalSlicer(int layers) : layers_(layers), step_(std::numbers::pi / layers) {}

  std::vector<Layer> Slice(const std::vector<Eigen::Vector3f>& pts, double) const override {
    std::vector<Layer> out(layers_);
    for (int k = 0; k < layers_; ++k) out[k] = {k, k * step_, (k + 1) * step_, {}};
    for (std::uint32_t i = 0; i < pts.size(); ++i) {
      const Eigen::Vector3f& p = pts[i];
      const double theta = std::atan2(std::hypot(p.y(), p.z()), p.x());
      const int k = std::clamp(static_cast<int>(theta / step_), 0, layers_ - 1);
      out[k].points.push_back(i);
    }
    return out;
  }
  int layers() const override { return layers_; }
  double EquatorLayerWidth(double r) const override { return r * step_; }
  std::string name() const override { return "conical"; }

 private:
  int layers_;
  double step_;
};

class PlanarSlicer final : public Slicer {
 public:
  explicit PlanarSlicer(int layers) : layers_(layers) {}

  std::vector<Layer> Slice(const std::vector<Eigen::Vector3f>& pts, double r) const override {
    const double t = 2.0 * r / layers_;
    std::vector<Layer> out(layers_);
    for (int k = 0; k < layers_; ++k) out[k] = {k, k * t, (k + 1) * t, {}};
    for (std::uint32_t i = 0; i < pts.size(); ++i) {
      const int k = std::clamp(static_cast<int>((r - pts[i].x()) / t), 0, layers_ - 1);
      out[k].points.push_back(i);
    }
    return out;
  }
  int layers() const override { return layers_; }
  double EquatorLayerWidth(double r) const override { return 2.0 * r / layers_; }
  std::string name() const override { return "planar"; }

 private:
  int layers_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<Slicer>> MakeConicalSlicer(double step_deg) {
  const double n = 180.0 / step_deg;
  if (!std::isfinite(n) || n < 4 || std::abs(n - std::round(n)) > 1e-9 || n > 3600) {
    return absl::InvalidArgumentError(absl::StrCat("conical slicing step ", step_deg,
                                                   " deg must divide 180 deg into 4..3600 layers"));
  }
  return std::make_unique<ConicalSlicer>(static_cast<int>(std::round(n)));
}

absl::StatusOr<std::unique_ptr<Slicer>> MakePlanarSlicer(int layers) {
  if (layers < 4 || layers > 3600) {
    return absl::InvalidArgumentError(
        absl::StrCat("planar slicing needs 4..3600 layers, got ", layers));
  }
  return std::make_unique<PlanarSlicer>(layers);
}

}  // namespace inkcell::planning
