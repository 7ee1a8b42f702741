// PCD reader (DATA ascii, binary and binary_compressed): header, field layout and the three
// payload encodings; the LZF block itself is decoded in cloud_io_lzf.cc.
#include <algorithm>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_join.h"
#include "common/cloud_io_internal.h"

namespace inkcell::cloud_io_internal {
namespace {

struct PcdField {
  std::string name;
  std::size_t size = 4;
  char type = 'F';
  std::size_t count = 1;
  std::size_t offset = 0;  // within a point (binary) / first token index (ascii)
  Scalar scalar = Scalar::kFloat32;
};

std::optional<Scalar> PcdScalar(char type, std::size_t size) {
  if (type == 'F') {
    if (size == 4) return Scalar::kFloat32;
    if (size == 8) return Scalar::kFloat64;
    return std::nullopt;
  }
  if (type == 'I' || type == 'U') {
    const bool u = type == 'U';
    if (size == 1) return u ? Scalar::kUint8 : Scalar::kInt8;
    if (size == 2) return u ? Scalar::kUint16 : Scalar::kInt16;
    if (size == 4) return u ? Scalar::kUint32 : Scalar::kInt32;
    if (size == 8) return std::nullopt;  // 64-bit integers: accepted below as opaque bytes
  }
  return std::nullopt;
}

}  // namespace

absl::Status ParsePcd(absl::string_view bytes, absl::string_view name,
                      const CloudReadOptions& options, PointCloud* cloud, CloudReadReport* report) {
  LineCursor cur(bytes, 0, 0);
  absl::string_view line;
  std::vector<absl::string_view> fields, sizes, types, counts;
  std::optional<std::uint64_t> width, height, points;
  std::string data;
  bool have_fields = false, have_size = false, have_type = false, have_count = false;
  while (cur.Next(&line)) {
    const std::int64_t ln = cur.line_number();
    const absl::string_view stripped = absl::StripLeadingAsciiWhitespace(line);
    if (stripped.empty() || stripped[0] == '#') continue;
    std::vector<absl::string_view> t = SplitTokens(line);
    const absl::string_view kw = t[0];
    std::vector<absl::string_view> rest(t.begin() + 1, t.end());
    auto need_values = [&]() -> absl::Status {
      if (rest.empty()) {
        return Bad(name, "PCD header line ", ln, ": malformed header line ", Quote(line), " ('", kw,
                   "' needs a value)");
      }
      return absl::OkStatus();
    };
    auto once = [&](bool* seen) -> absl::Status {
      if (*seen) return Bad(name, "PCD header line ", ln, ": '", kw, "' given twice");
      *seen = true;
      return need_values();
    };
    auto count_value = [&](std::optional<std::uint64_t>* out) -> absl::Status {
      if (out->has_value()) return Bad(name, "PCD header line ", ln, ": '", kw, "' given twice");
      std::uint64_t v = 0;
      if (rest.size() != 1 || !ParseCount(rest[0], &v)) {
        return Bad(name, "PCD header line ", ln, ": malformed header line ", Quote(line), " ('", kw,
                   "' must be one non-negative integer)");
      }
      *out = v;
      return absl::OkStatus();
    };
    absl::Status s;
    if (kw == "VERSION" || kw == "VIEWPOINT") {
      continue;  // informational; the viewpoint is not applied (values are returned as stored)
    } else if (kw == "FIELDS" || kw == "COLUMNS") {
      if (s = once(&have_fields); s.ok()) fields = rest;
    } else if (kw == "SIZE") {
      if (s = once(&have_size); s.ok()) sizes = rest;
    } else if (kw == "TYPE") {
      if (s = once(&have_type); s.ok()) types = rest;
    } else if (kw == "COUNT") {
      if (s = once(&have_count); s.ok()) counts = rest;
    } else if (kw == "WIDTH") {
      s = count_value(&width);
    } else if (kw == "HEIGHT") {
      s = count_value(&height);
    } else if (kw == "POINTS") {
      s = count_value(&points);
    } else if (kw == "DATA") {
      if (rest.size() != 1) {
        return Bad(name, "PCD header line ", ln, ": malformed header line ", Quote(line),
                   " (expected 'DATA ascii|binary|binary_compressed')");
      }
      data = absl::AsciiStrToLower(rest[0]);
      if (data != "ascii" && data != "binary" && data != "binary_compressed") {
        return Bad(name, "PCD header line ", ln, ": unknown DATA encoding ", Quote(rest[0]),
                   " (expected ascii, binary or binary_compressed)");
      }
      break;
    } else {
      return Bad(name, "PCD header line ", ln, ": malformed header line ", Quote(line),
                 " (unknown keyword ", Quote(kw), ")");
    }
    if (!s.ok()) return s;
  }
  if (data.empty()) return Bad(name, "PCD header has no DATA line (file truncated?)");
  report->encoding = data;
  if (!have_fields) return Bad(name, "PCD header has no FIELDS line");
  if (!have_size) return Bad(name, "PCD header has no SIZE line");
  if (!have_type) return Bad(name, "PCD header has no TYPE line");
  if (sizes.size() != fields.size() || types.size() != fields.size() ||
      (have_count && counts.size() != fields.size())) {
    return Bad(name, "PCD header: FIELDS has ", fields.size(), " entries but SIZE has ",
               sizes.size(), ", TYPE ", types.size(), " and COUNT ",
               have_count ? absl::StrCat(counts.size()) : std::string("(absent)"));
  }

  // Per-point layout. The stride is bounded so no later multiplication can overflow.
  constexpr std::size_t kMaxStride = std::size_t{1} << 20;
  std::vector<PcdField> f(fields.size());
  std::size_t stride = 0;
  std::size_t tokens = 0;
  int ix = -1, iy = -1, iz = -1;
  for (std::size_t k = 0; k < f.size(); ++k) {
    f[k].name = std::string(fields[k]);
    std::uint64_t size = 0, count = 1;
    if (!ParseCount(sizes[k], &size) || (size != 1 && size != 2 && size != 4 && size != 8)) {
      return Bad(name, "PCD field '", f[k].name, "' has SIZE ", Quote(sizes[k]),
                 " (expected 1, 2, 4 or 8)");
    }
    if (types[k].size() != 1 || (types[k][0] != 'F' && types[k][0] != 'I' && types[k][0] != 'U')) {
      return Bad(name, "PCD field '", f[k].name, "' has TYPE ", Quote(types[k]),
                 " (expected F, I or U)");
    }
    if (have_count && (!ParseCount(counts[k], &count) || count == 0 || count > kMaxStride)) {
      return Bad(name, "PCD field '", f[k].name, "' has COUNT ", Quote(counts[k]),
                 " (expected a positive integer)");
    }
    f[k].size = static_cast<std::size_t>(size);
    f[k].type = types[k][0];
    f[k].count = static_cast<std::size_t>(count);
    const std::optional<Scalar> sc = PcdScalar(f[k].type, f[k].size);
    if (f[k].type == 'F' && !sc) {
      return Bad(name, "PCD field '", f[k].name, "' has TYPE F with SIZE ", f[k].size,
                 " (floats must be 4 or 8 bytes)");
    }
    f[k].scalar = sc.value_or(Scalar::kUint8);
    f[k].offset = stride;
    stride += f[k].size * f[k].count;
    tokens += f[k].count;
    if (stride > kMaxStride) {
      return Bad(name, "PCD point size exceeds ", kMaxStride, " bytes at field '", f[k].name, "'");
    }
    if (f[k].name == "x") ix = static_cast<int>(k);
    if (f[k].name == "y") iy = static_cast<int>(k);
    if (f[k].name == "z") iz = static_cast<int>(k);
  }
  for (auto [idx, axis] : {std::pair{ix, "x"}, {iy, "y"}, {iz, "z"}}) {
    if (idx < 0) {
      return Bad(name, "PCD FIELDS (", absl::StrJoin(fields, " "), ") has no '", axis, "' field");
    }
    const PcdField& fd = f[idx];
    if (fd.type != 'F' || fd.count != 1) {
      return Bad(name, "PCD field '", axis, "' must be TYPE F, SIZE 4 or 8, COUNT 1; got TYPE ",
                 std::string(1, fd.type), " SIZE ", fd.size, " COUNT ", fd.count);
    }
  }

  // Point count: WIDTH × HEIGHT must agree with POINTS when both are given.
  if (!width && !points) return Bad(name, "PCD header has neither WIDTH nor POINTS");
  const std::uint64_t h = height.value_or(1);
  const std::uint64_t w = width.value_or(points.value_or(0) / (h == 0 ? 1 : h));
  std::uint64_t wh = 0;
  if (__builtin_mul_overflow(w, h, &wh)) {
    return Bad(name, "PCD WIDTH ", w, " × HEIGHT ", h, " overflows");
  }
  if (points && *points != wh) {
    return Bad(name, "PCD WIDTH × HEIGHT = ", w, " × ", h, " = ", wh, " does not match POINTS ",
               *points);
  }
  report->declared_points = static_cast<std::size_t>(wh);
  if (absl::Status s = CheckDeclaredCount(name, "PCD header", wh, options); !s.ok()) return s;
  const std::size_t n = static_cast<std::size_t>(wh);
  const absl::string_view payload = bytes.substr(cur.pos());

  if (data == "ascii") {
    const std::size_t cap = payload.size() / (2 * tokens) + 1;
    cloud->points.reserve(std::min(n, cap));
    std::size_t i = 0;
    while (cur.NextNonBlank(&line)) {
      const std::int64_t ln = cur.line_number();
      if (i == n) {
        return Bad(name, "PCD ascii data has more lines than the ", n, " points declared (line ",
                   ln, ": ", Quote(line), ")");
      }
      Tokenizer tok(line);
      absl::string_view t;
      float xyz[3] = {0, 0, 0};
      std::size_t j = 0;
      for (std::size_t k = 0; k < f.size(); ++k) {
        for (std::size_t c = 0; c < f[k].count; ++c, ++j) {
          if (!tok.Next(&t)) {
            return Bad(name, "PCD line ", ln, ": point ", i, " has ", j, " values, expected ",
                       tokens, " (nothing for field '", f[k].name, "')");
          }
          const int kk = static_cast<int>(k);
          bool ok;
          if (kk == ix || kk == iy || kk == iz) {
            ok = ParseCoord(t, f[k].scalar, &xyz[kk == ix ? 0 : kk == iy ? 1 : 2]);
          } else {
            double d;
            ok = ParseReal<double>(t, &d);
          }
          if (!ok) {
            return Bad(name, "PCD line ", ln, ": point ", i, " field '", f[k].name,
                       "' is not a number: ", Quote(t));
          }
        }
      }
      if (tok.Next(&t)) {
        return Bad(name, "PCD line ", ln, ": point ", i, " has more than the ", tokens,
                   " values the FIELDS/COUNT declare (extra ", Quote(t), ")");
      }
      cloud->points.emplace_back(xyz[0], xyz[1], xyz[2]);
      ++i;
    }
    if (i != n) {
      return Bad(name, "PCD ascii data truncated: header declares ", n, " points but the file has ",
                 i, " data lines");
    }
    return absl::OkStatus();
  }

  const bool swap = HostIsBigEndian();  // PCD binary data is little-endian in practice (PCL/x86)
  if (data == "binary") {
    if (n > payload.size() / stride) {
      return Bad(name, "PCD binary data truncated: header declares ", n, " points × ", stride,
                 " bytes but only ", payload.size(), " bytes follow the header");
    }
    if (!OnlyWhitespace(payload.substr(n * stride))) {
      return Bad(name, "PCD binary data is ", payload.size(), " bytes but POINTS ", n, " × ",
                 stride, " bytes = ", n * stride,
                 "; the declared count does not match the payload");
    }
    const CoordSource xyz[3] = {{payload.data() + f[ix].offset, stride, f[ix].scalar},
                                {payload.data() + f[iy].offset, stride, f[iy].scalar},
                                {payload.data() + f[iz].offset, stride, f[iz].scalar}};
    cloud->points.resize(n);
    ExtractCoords(xyz, n, swap, cloud->points.data());
    return absl::OkStatus();
  }

  // binary_compressed: uint32 compressed size, uint32 uncompressed size, LZF block. The
  // uncompressed data is field-major (all x, then all y, ...), see PCL's writeBinaryCompressed.
  if (payload.size() < 8) {
    return Bad(name, "PCD binary_compressed data truncated: ", payload.size(),
               " bytes after the header, need at least the 8-byte size prefix");
  }
  const std::uint32_t csize = Load<std::uint32_t>(payload.data(), swap);
  const std::uint32_t usize = Load<std::uint32_t>(payload.data() + 4, swap);
  const std::size_t expected = n * stride;  // n ≤ max_points and stride ≤ 1 MiB: no overflow
  if (csize > payload.size() - 8) {
    return Bad(name, "PCD binary_compressed compressed size ", csize, " exceeds the ",
               payload.size() - 8, " bytes that follow the size prefix (truncated)");
  }
  if (usize != expected) {
    return Bad(name, "PCD binary_compressed uncompressed size ", usize,
               " does not match POINTS × point size = ", n, " × ", stride, " = ", expected);
  }
  // One 3-byte back-reference yields at most 264 bytes: reject impossible ratios before the
  // allocation below.
  if (static_cast<std::uint64_t>(usize) > static_cast<std::uint64_t>(csize) * 88 + 32) {
    return Bad(name, "PCD binary_compressed uncompressed size ", usize,
               " is impossible for a compressed size of ", csize);
  }
  if (!OnlyWhitespace(payload.substr(8 + csize))) {
    return Bad(name, "PCD binary_compressed has ", payload.size() - 8 - csize,
               " bytes after the compressed block of ", csize, " bytes");
  }
  std::vector<char> raw(usize);
  if (absl::Status s = LzfDecompress(payload.substr(8, csize), raw.data(), raw.size(), name);
      !s.ok()) {
    return s;
  }
  auto src = [&](int k) {
    return CoordSource{raw.data() + f[k].offset * n, f[k].size, f[k].scalar};
  };
  const CoordSource xyz[3] = {src(ix), src(iy), src(iz)};
  cloud->points.resize(n);
  ExtractCoords(xyz, n, swap, cloud->points.data());
  return absl::OkStatus();
}

}  // namespace inkcell::cloud_io_internal
