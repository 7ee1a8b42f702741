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

// The first index in [x, n) whose byte is non-zero (want_set) or zero (!want_set); n if none.
// Eight bytes at a time over long uniform stretches (a mask row is mostly a few long runs).
int Next(const std::uint8_t* p, int x, int n, bool want_set) {
  constexpr std::uint64_t kOnes = 0x0101010101010101ull, kHighs = 0x8080808080808080ull;
  while (x + 8 <= n) {
    std::uint64_t v;
    std::memcpy(&v, p + x, 8);
    // No byte of interest in these eight: all zero (looking for a set one), or none zero.
    const bool none = want_set ? v == 0 : ((v - kOnes) & ~v & kHighs) == 0;
    if (!none) break;
    x += 8;
  }
  while (x < n && (p[x] != 0) != want_set) ++x;
  return x;
}

// Runs of pixels whose value equals `set` (non-zero for the mask, zero for its complement), per
// row.
std::vector<std::vector<Run>> Runs(const Mask& m, bool set) {
  std::vector<std::vector<Run>> rows(static_cast<std::size_t>(m.height));
  for (int y = 0; y < m.height; ++y) {
    const std::uint8_t* p = m.data.data() + static_cast<std::size_t>(y) * m.width;
    int x = Next(p, 0, m.width, set);
    while (x < m.width) {
      const int x1 = Next(p, x, m.width, !set);
      rows[y].push_back({x, x1});
      x = Next(p, x1, m.width, set);
    }
  }
  return rows;
}

// The union over the disc's rows of each source row's runs widened by that row's half width,
// painted with `value` on an image filled with !value.
Mask Grow(const Mask& m, int r, bool set) {
  const std::vector<std::vector<Run>> runs = Runs(m, set);
  const std::vector<int> w = HalfWidths(r);
  // Per row: how many rows above it have runs, and how many are one run over the whole width
  // (a window holding such a row is painted whole, one holding no run not at all).
  std::vector<int> with_runs(m.height + 1, 0), whole(m.height + 1, 0);
  for (int y = 0; y < m.height; ++y) {
    with_runs[y + 1] = with_runs[y] + !runs[y].empty();
    whole[y + 1] =
        whole[y] + (runs[y].size() == 1 && runs[y][0].x0 == 0 && runs[y][0].x1 == m.width);
  }
  Mask out = MakeMask(m.width, m.height);
  if (!set) std::fill(out.data.begin(), out.data.end(), 1);
  std::vector<Run> row;
  for (int y = 0; y < m.height; ++y) {
    const int lo = std::max(0, y - r), hi = std::min(m.height - 1, y + r);
    if (with_runs[hi + 1] == with_runs[lo]) continue;
    std::uint8_t* q = out.data.data() + static_cast<std::size_t>(y) * m.width;
    if (whole[hi + 1] != whole[lo]) {
      std::memset(q, set ? 1 : 0, static_cast<std::size_t>(m.width));
      continue;
    }
    row.clear();
    for (int sy = lo; sy <= hi; ++sy) {
      const int hw = w[sy - y + r];
      for (const Run& s : runs[sy]) {
        row.push_back({std::max(0, s.x0 - hw), std::min(m.width, s.x1 + hw)});
      }
    }
    std::sort(row.begin(), row.end(), [](const Run& a, const Run& b) { return a.x0 < b.x0; });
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
