// The panel surface around every point of a ball, so grooves are found as valleys relative to it
// (DESIGN §4.6) rather than as a band below the fitted sphere: on a pillowed or out-of-round ball
// a panel centre can lie 1–2 mm below the sphere and is still no groove.
//
// Input: the cleaned (voxel) cloud centred on the fitted sphere. Over a grid of `cell_mm` cells,
// each cell fits the panel surface around it (points within `radius_mm`) as a quadric in
// (tangent x, tangent y) of the radial height h = ‖p‖ − R: an upper envelope, starting at the
// `start_quantile` of h and refitted on the points no more than `tolerance_mm` below the fit,
// so groove points (deeper) drop out. Relief(q) is how far q lies below the panel surface of its
// cell, mm (positive in a groove); NaN when q's cell has no fit.
//
//   inkcell::scan::LocalSurface surface(centred_voxels, radius_mm, {});
//   double relief = surface.Relief(q);   // mm below the local panel surface
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "Eigen/Core"
#include "absl/container/flat_hash_map.h"
#include "absl/status/status.h"

namespace inkcell::scan {

struct LocalSurfaceOptions {
  double cell_mm = 3.0;          ///< one panel fit per cell of this edge
  double radius_mm = 9.0;        ///< neighbourhood of a fit (≈ 1.5 groove widths)
  double tolerance_mm = 0.2;     ///< points this far below the fit still count as panel
  double start_quantile = 0.75;  ///< first estimate of the panel height
  int iterations = 3;
  std::size_t min_points = 12;  ///< fewer panel points: no fit for the cell
  absl::Status Validate() const;
};

class LocalSurface {
 public:
  /// `centred`: points with the sphere centre at the origin (mm); `radius_mm`: fitted radius.
  /// Keeps no reference to the points.
  LocalSurface(const std::vector<Eigen::Vector3f>& centred, double radius_mm,
               const LocalSurfaceOptions& options);

  /// Depth of q (centred, mm) below the panel surface around it, mm; NaN without a fit there.
  double Relief(const Eigen::Vector3f& q) const;
  std::size_t cells() const { return fits_.size(); }
  /// The highest panel surface of any fit above the sphere, mm (at the cells' centres).
  double max_panel_height() const { return max_height_; }
  std::size_t cells_without_fit() const { return unfitted_; }

 private:
  struct Fit {
    Eigen::Vector3f origin;  // cell centre (mean of its points)
    Eigen::Vector3f e1, e2;  // tangent basis at origin
    float c[6] = {};         // h = c0 + c1·x + c2·y + c3·x² + c4·x·y + c5·y²
  };
  const Fit* FitAt(std::int64_t x, std::int64_t y, std::int64_t z) const;  // cell (x, y, z)

  double radius_;
  double inv_cell_;
  std::vector<Fit> fits_;
  // Cell → index into fits_: over the fits' box (one cell of margin) where it holds few cells
  // per fit (dense_, lo_, n_; −1 for none), else hashed (index_).
  std::vector<std::int32_t> dense_;
  std::int64_t lo_[3] = {0, 0, 0}, n_[3] = {0, 0, 0};
  absl::flat_hash_map<std::uint64_t, std::uint32_t> index_;
  std::size_t unfitted_ = 0;
  double max_height_ = 0;
};

}  // namespace inkcell::scan
