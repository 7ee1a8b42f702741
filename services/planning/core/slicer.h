// Slicing of the groove cloud into layers (seed paper §2.2).
//
// Conical (the paper's method): layers are bounded by cones about the ball's X axis at polar
// angles θₖ = k·Δθ; θ = atan2(‖(y, z)‖, x). With Δθ = 3.6° there are 49 cones and 50 layers,
// layer 0 and layer 49 being the polar caps. Every layer meets the sphere at the same angle, so
// layers near the poles are as wide on the surface as at the equator.
// Planar (the conventional method, for comparison): the same number of parallel slabs
// perpendicular to X over [−R, R]; near the poles the slabs meet the sphere at a grazing angle and
// become wide on the surface.
//
//   std::unique_ptr<inkcell::planning::Slicer> s = inkcell::planning::MakeConicalSlicer(3.6);
//   std::vector<inkcell::planning::Layer> layers = s->Slice(groove_B, radius_mm);
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"

namespace inkcell::planning {

/// One slice. Layer 0 is at the +X pole.
struct Layer {
  int index = 0;
  double lower = 0, upper = 0;        ///< bounds: polar angle (rad) or distance along −X (mm)
  std::vector<std::uint32_t> points;  ///< indices into the sliced cloud
};

class Slicer {
 public:
  virtual ~Slicer() = default;
  /// Assigns every point of `points_B` (ball frame, centred, mm) to exactly one layer.
  virtual std::vector<Layer> Slice(const std::vector<Eigen::Vector3f>& points_B,
                                   double radius_mm) const = 0;
  /// Number of layers.
  virtual int layers() const = 0;
  /// Width of a layer on the sphere of radius `radius_mm` at the equator, mm.
  virtual double EquatorLayerWidth(double radius_mm) const = 0;
  virtual std::string name() const = 0;
};

/// Conical slicer with step `step_deg`; INVALID_ARGUMENT unless 180 / step_deg is an integer ≥ 4.
absl::StatusOr<std::unique_ptr<Slicer>> MakeConicalSlicer(double step_deg);
/// Planar slicer with `layers` slabs over the diameter; INVALID_ARGUMENT unless layers ≥ 4.
absl::StatusOr<std::unique_ptr<Slicer>> MakePlanarSlicer(int layers);

}  // namespace inkcell::planning
