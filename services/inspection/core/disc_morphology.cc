#include "services/inspection/core/disc_morphology.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>
#include <vector>

namespace inkcell::inspection {
namespace {

struct Run {
  int x0, x1;  // [x0, x1)
};

// Half widths of OpenCV's MORPH_ELLIPSE rows: |dx| <= round(r · sqrt((r² - dy²) / r²)), rounded
// as cvRound does (to nearest, ties to even).
std::vector<int> HalfWidths(int r) {
  std::vector<int> w(2 * r + 1);
  const double inv_r2 = 1.0 / (static_cast<double>(r) * r);
  for (int dy = -r; dy <= r; ++dy) {
    w[dy + r] = static_cast<int>(std::lrint(r * std::sqrt((r * r - dy * dy) * inv_r2)));
  }
  return w;
}

// Runs of pixels whose value equals `set` (1 for the mask, 0 for its complement), per row.
std::vector<std::vector<Run>> Runs(const Mask& m, bool set) {
  std::vector<std::vector<Run>> rows(static_cast<std::size_t>(m.height));
  for (int y = 0; y < m.height; ++y) {
    const std::uint8_t* p = m.data.data() + static_cast<std::size_t>(y) * m.width;
    int x = 0;
    while (x < m.width) {
      while (x < m.width && (p[x] != 0) != set) ++x;
      const int x0 = x;
      while (x < m.width && (p[x] != 0) == set) ++x;
      if (x > x0) rows[y].push_back({x0, x});
    }
  }
  return rows;
}

// The union over the disc's rows of each source row's runs widened by that row's half width,
// painted with `value` on an image filled with !value.
Mask Grow(const Mask& m, int r, bool set) {
  const std::vector<std::vector<Run>> runs = Runs(m, set);
  const std::vector<int> w = HalfWidths(r);
  Mask out = MakeMask(m.width, m.height);
  if (!set) std::fill(out.data.begin(), out.data.end(), 1);
  std::vector<Run> row;
  for (int y = 0; y < m.height; ++y) {
    row.clear();
    for (int dy = -r; dy <= r; ++dy) {
      const int sy = y + dy;
      if (sy < 0 || sy >= m.height) continue;
      for (const Run& s : runs[sy]) {
        row.push_back({std::max(0, s.x0 - w[dy + r]), std::min(m.width, s.x1 + w[dy + r])});
      }
    }
    if (row.empty()) continue;
    std::sort(row.begin(), row.end(), [](const Run& a, const Run& b) { return a.x0 < b.x0; });
    std::uint8_t* q = out.data.data() + static_cast<std::size_t>(y) * m.width;
    int x0 = row[0].x0, x1 = row[0].x1;
    auto paint = [&] { std::memset(q + x0, set ? 1 : 0, static_cast<std::size_t>(x1 - x0)); };
    for (std::size_t i = 1; i < row.size(); ++i) {
      if (row[i].x0 > x1) {
        paint();
        x0 = row[i].x0;
        x1 = row[i].x1;
      } else {
        x1 = std::max(x1, row[i].x1);
      }
    }
    paint();
  }
  return out;
}

Mask Normalised(const Mask& m) {
  Mask out = m;
  for (std::uint8_t& v : out.data) v = v != 0 ? 1 : 0;
  return out;
}

}  // namespace

Mask DilateDisc(const Mask& m, int r) { return r <= 0 ? Normalised(m) : Grow(m, r, true); }

// An erosion is the dilation of the unset pixels (outside the image is set, so it grows nothing).
Mask ErodeDisc(const Mask& m, int r) { return r <= 0 ? Normalised(m) : Grow(m, r, false); }

}  // namespace inkcell::inspection
