// inkcell's point cloud: contiguous float xyz with optional per-point colour and label.
//
// This is the type every header passes around; PCL types never appear in a header. Coordinates
// are millimetres in whatever frame the owner documents (scanner frame S unless said otherwise).
//
//   inkcell::PointCloud cloud;
//   cloud.points.push_back({1.f, 2.f, 3.f});
//   cloud.labels.assign(cloud.size(), 0);   // optional: empty or one per point
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "Eigen/Core"
#include "common/color.h"

namespace inkcell {

/// A set of 3D points. `colors` and `labels` are either empty or have one entry per point.
struct PointCloud {
  std::vector<Eigen::Vector3f> points;
  std::vector<Rgb> colors;
  std::vector<std::int32_t> labels;

  std::size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
  bool has_colors() const { return !colors.empty() && colors.size() == points.size(); }
  bool has_labels() const { return !labels.empty() && labels.size() == points.size(); }
};

}  // namespace inkcell
