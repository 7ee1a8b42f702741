// PLY reader (ascii, binary little and big endian): header, vertex layout, the vertex element
// read and every other element checked and skipped.
#include <algorithm>
#include <cstdint>
#include <iterator>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/ascii.h"
#include "common/cloud_io_internal.h"

namespace inkcell::cloud_io_internal {
namespace {

enum class PlyEncoding { kAscii, kBinaryLittle, kBinaryBig };

struct PlyProperty {
  std::string name;
  bool is_list = false;
  Scalar type = Scalar::kFloat32;      // scalar type, or the list's item type
  Scalar count_type = Scalar::kUint8;  // list only
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> props;
  std::int64_t line = 0;  // header line that declared it

  bool fixed_size() const {
    return std::none_of(props.begin(), props.end(), [](const PlyProperty& p) { return p.is_list; });
  }
  std::size_t fixed_stride() const {  // only meaningful when fixed_size()
    std::size_t s = 0;
    for (const PlyProperty& p : props) s += ScalarSize(p.type);
    return s;
  }
  // Fewest bytes one binary instance can take (lists at zero items).
  std::size_t min_stride() const {
    std::size_t s = 0;
    for (const PlyProperty& p : props) s += ScalarSize(p.is_list ? p.count_type : p.type);
    return s;
  }
};

struct PlyHeader {
  PlyEncoding encoding = PlyEncoding::kAscii;
  std::vector<PlyElement> elements;
  std::size_t body_offset = 0;
  std::int64_t header_lines = 0;
};

std::optional<Scalar> PlyScalarFromName(absl::string_view s) {
  if (s == "char" || s == "int8") return Scalar::kInt8;
  if (s == "uchar" || s == "uint8") return Scalar::kUint8;
  if (s == "short" || s == "int16") return Scalar::kInt16;
  if (s == "ushort" || s == "uint16") return Scalar::kUint16;
  if (s == "int" || s == "int32") return Scalar::kInt32;
  if (s == "uint" || s == "uint32") return Scalar::kUint32;
  if (s == "float" || s == "float32") return Scalar::kFloat32;
  if (s == "double" || s == "float64") return Scalar::kFloat64;
  return std::nullopt;
}

absl::string_view PlyEncodingName(PlyEncoding e) {
  switch (e) {
    case PlyEncoding::kAscii:
      return "ascii";
    case PlyEncoding::kBinaryLittle:
      return "binary_little_endian";
    case PlyEncoding::kBinaryBig:
      return "binary_big_endian";
  }
  return "?";
}

absl::StatusOr<PlyHeader> ParsePlyHeader(absl::string_view bytes, absl::string_view name) {
  PlyHeader h;
  LineCursor cur(bytes, 0, 0);
  absl::string_view line;
  if (!cur.Next(&line) || absl::StripTrailingAsciiWhitespace(line) != "ply") {
    return Bad(name, "PLY: the first line must be 'ply', got ", Quote(line));
  }
  bool have_format = false;
  bool have_end = false;
  while (cur.Next(&line)) {
    const std::int64_t ln = cur.line_number();
    const std::vector<absl::string_view> t = SplitTokens(line);
    if (t.empty()) continue;  // tolerated: some writers leave blank header lines
    const absl::string_view kw = t[0];
    auto malformed = [&](absl::string_view expected) {
      return Bad(name, "PLY header line ", ln, ": malformed '", kw, "' line ", Quote(line),
                 " (expected '", expected, "')");
    };
    if (kw == "comment" || kw == "obj_info") continue;
    if (kw == "end_header") {
      if (t.size() != 1) return malformed("end_header");
      have_end = true;
      break;
    }
    if (kw == "format") {
      if (t.size() != 3) {
        return malformed("format <ascii|binary_little_endian|binary_big_endian> 1.0");
      }
      if (have_format) return Bad(name, "PLY header line ", ln, ": second 'format' line");
      if (t[1] == "ascii") {
        h.encoding = PlyEncoding::kAscii;
      } else if (t[1] == "binary_little_endian") {
        h.encoding = PlyEncoding::kBinaryLittle;
      } else if (t[1] == "binary_big_endian") {
        h.encoding = PlyEncoding::kBinaryBig;
      } else {
        return Bad(name, "PLY header line ", ln, ": unknown format ", Quote(t[1]),
                   " (expected ascii, binary_little_endian or binary_big_endian)");
      }
      if (t[2] != "1.0" && t[2] != "1") {
        return Bad(name, "PLY header line ", ln, ": unsupported PLY version ", Quote(t[2]),
                   " (only 1.0)");
      }
      have_format = true;
      continue;
    }
    if (kw == "element") {
      if (t.size() != 3) return malformed("element <name> <count>");
      PlyElement e;
      e.name = std::string(t[1]);
      e.line = ln;
      if (!ParseCount(t[2], &e.count)) {
        return Bad(name, "PLY header line ", ln, ": element '", t[1], "' count ", Quote(t[2]),
                   " is not a non-negative integer");
      }
      for (const PlyElement& other : h.elements) {
        if (other.name == e.name) {
          return Bad(name, "PLY header line ", ln, ": element '", e.name, "' declared twice");
        }
      }
      h.elements.push_back(std::move(e));
      continue;
    }
    if (kw == "property") {
      if (h.elements.empty()) {
        return Bad(name, "PLY header line ", ln, ": 'property' before any 'element'");
      }
      PlyElement& e = h.elements.back();
      PlyProperty p;
      if (t.size() >= 2 && t[1] == "list") {
        if (t.size() != 5) return malformed("property list <count type> <item type> <name>");
        const std::optional<Scalar> ct = PlyScalarFromName(t[2]);
        const std::optional<Scalar> it = PlyScalarFromName(t[3]);
        if (!ct) {
          return Bad(name, "PLY header line ", ln, ": unknown property type ", Quote(t[2]),
                     " for the count of list property '", t[4], "'");
        }
        if (!it) {
          return Bad(name, "PLY header line ", ln, ": unknown property type ", Quote(t[3]),
                     " for the items of list property '", t[4], "'");
        }
        if (!IsInteger(*ct)) {
          return Bad(name, "PLY header line ", ln, ": list property '", t[4], "' has count type '",
                     t[2], "'; the count type must be an integer type");
        }
        p.is_list = true;
        p.count_type = *ct;
        p.type = *it;
        p.name = std::string(t[4]);
      } else {
        if (t.size() != 3) return malformed("property <type> <name>");
        const std::optional<Scalar> st = PlyScalarFromName(t[1]);
        if (!st) {
          return Bad(name, "PLY header line ", ln, ": unknown property type ", Quote(t[1]),
                     " for property '", t[2], "'");
        }
        p.type = *st;
        p.name = std::string(t[2]);
      }
      for (const PlyProperty& other : e.props) {
        if (other.name == p.name) {
          return Bad(name, "PLY header line ", ln, ": property '", p.name,
                     "' declared twice in element '", e.name, "'");
        }
      }
      e.props.push_back(std::move(p));
      continue;
    }
    return Bad(name, "PLY header line ", ln, ": malformed header line ", Quote(line),
               " (unknown keyword ", Quote(kw), ")");
  }
  if (!have_end) {
    return Bad(name, "PLY header has no 'end_header' line (", cur.line_number(),
               " lines read; file truncated or not a PLY file)");
  }
  if (!have_format) return Bad(name, "PLY header has no 'format' line");
  for (const PlyElement& e : h.elements) {
    if (e.props.empty() && e.count > 0) {
      return Bad(name, "PLY header line ", e.line, ": element '", e.name, "' has ", e.count,
                 " instances but no properties");
    }
  }
  h.body_offset = cur.pos();
  h.header_lines = cur.line_number();
  return h;
}

// What the reader does with each vertex property.
enum class Role : std::uint8_t { kSkip, kX, kY, kZ, kRed, kGreen, kBlue, kLabel };
constexpr int kNumRoles = 8;

struct VertexLayout {
  std::vector<Role> roles;  // one per property
  bool colors = false;
  bool labels = false;
};

absl::StatusOr<VertexLayout> MakeVertexLayout(const PlyElement& v, absl::string_view name) {
  VertexLayout L;
  L.roles.assign(v.props.size(), Role::kSkip);
  int found[kNumRoles];
  std::fill(std::begin(found), std::end(found), -1);
  auto role_of = [](absl::string_view n) {
    if (n == "x") return Role::kX;
    if (n == "y") return Role::kY;
    if (n == "z") return Role::kZ;
    if (n == "red") return Role::kRed;
    if (n == "green") return Role::kGreen;
    if (n == "blue") return Role::kBlue;
    if (n == "label") return Role::kLabel;
    return Role::kSkip;
  };
  for (std::size_t k = 0; k < v.props.size(); ++k) {
    const Role r = role_of(v.props[k].name);
    if (r != Role::kSkip) found[static_cast<int>(r)] = static_cast<int>(k);
  }
  for (Role r : {Role::kX, Role::kY, Role::kZ}) {
    const int k = found[static_cast<int>(r)];
    const char* axis = r == Role::kX ? "x" : r == Role::kY ? "y" : "z";
    if (k < 0) {
      return Bad(name, "PLY element 'vertex' (header line ", v.line, ") has no property '", axis,
                 "'");
    }
    if (v.props[k].is_list) {
      return Bad(name, "PLY vertex property '", axis,
                 "' is a list; coordinates must be scalar float or double");
    }
    L.roles[k] = r;
  }
  // Colours only as the usual uchar triple; other encodings are skipped like any extra property.
  const int kr = found[static_cast<int>(Role::kRed)];
  const int kg = found[static_cast<int>(Role::kGreen)];
  const int kb = found[static_cast<int>(Role::kBlue)];
  auto is_uchar = [&](int k) {
    return k >= 0 && !v.props[k].is_list && v.props[k].type == Scalar::kUint8;
  };
  if (is_uchar(kr) && is_uchar(kg) && is_uchar(kb)) {
    L.roles[kr] = Role::kRed;
    L.roles[kg] = Role::kGreen;
    L.roles[kb] = Role::kBlue;
    L.colors = true;
  }
  const int kl = found[static_cast<int>(Role::kLabel)];
  if (kl >= 0 && !v.props[kl].is_list && IsInteger(v.props[kl].type)) {
    L.roles[kl] = Role::kLabel;
    L.labels = true;
  }
  return L;
}

absl::Status PlyLabelRange(absl::string_view name, std::size_t i, std::int64_t v) {
  return Bad(name, "PLY vertex ", i, ": label ", v, " does not fit a 32-bit signed integer");
}

// Skips one non-vertex element of a binary body.
absl::Status SkipBinaryElement(absl::string_view name, const PlyElement& e, absl::string_view body,
                               bool swap, std::size_t* pos) {
  // No instances (the only way an element may have no properties): no bytes, and no stride to
  // divide by.
  if (e.count == 0) return absl::OkStatus();
  const std::size_t left = body.size() - *pos;
  if (e.fixed_size()) {
    const std::size_t stride = e.fixed_stride();
    if (e.count > left / stride) {
      return Bad(name, "PLY binary payload truncated: element '", e.name, "' declares ", e.count,
                 " × ", stride, " bytes but only ", left, " bytes remain");
    }
    *pos += static_cast<std::size_t>(e.count) * stride;
    return absl::OkStatus();
  }
  // Every instance takes at least one byte, so this loop is bounded by the payload size.
  for (std::uint64_t i = 0; i < e.count; ++i) {
    for (const PlyProperty& p : e.props) {
      const std::size_t head = ScalarSize(p.is_list ? p.count_type : p.type);
      if (body.size() - *pos < head) {
        return Bad(name, "PLY binary payload truncated in element '", e.name, "' instance ", i,
                   " of ", e.count, " (property '", p.name, "')");
      }
      if (!p.is_list) {
        *pos += head;
        continue;
      }
      const std::int64_t n = LoadAsInt(body.data() + *pos, p.count_type, swap);
      *pos += head;
      if (n < 0) {
        return Bad(name, "PLY element '", e.name, "' instance ", i, ": list '", p.name,
                   "' has negative length ", n);
      }
      const std::size_t item = ScalarSize(p.type);
      if (static_cast<std::uint64_t>(n) > (body.size() - *pos) / item) {
        return Bad(name, "PLY binary payload truncated in element '", e.name, "' instance ", i,
                   ": list '", p.name, "' of ", n, " items runs past the end of the file");
      }
      *pos += static_cast<std::size_t>(n) * item;
    }
  }
  return absl::OkStatus();
}

absl::Status ReadBinaryVertices(absl::string_view name, const PlyElement& v, const VertexLayout& L,
                                absl::string_view body, bool swap, std::size_t* pos,
                                PointCloud* cloud) {
  const std::size_t left = body.size() - *pos;
  const std::size_t min_stride = v.min_stride();
  if (v.count > left / min_stride) {
    return Bad(name, "PLY binary payload truncated: 'element vertex ", v.count, "' needs at least ",
               v.count, " × ", min_stride, " bytes but only ", left, " bytes follow the header");
  }
  const std::size_t n = static_cast<std::size_t>(v.count);
  if (v.fixed_size()) {
    const std::size_t stride = min_stride;
    const char* base = body.data() + *pos;
    std::size_t offs[kNumRoles] = {};
    Scalar types[kNumRoles] = {};
    std::size_t off = 0;
    for (std::size_t k = 0; k < v.props.size(); ++k) {
      offs[static_cast<int>(L.roles[k])] = off;
      types[static_cast<int>(L.roles[k])] = v.props[k].type;
      off += ScalarSize(v.props[k].type);
    }
    auto src = [&](Role r) {
      return CoordSource{base + offs[static_cast<int>(r)], stride, types[static_cast<int>(r)]};
    };
    const CoordSource xyz[3] = {src(Role::kX), src(Role::kY), src(Role::kZ)};
    cloud->points.resize(n);
    ExtractCoords(xyz, n, swap, cloud->points.data());
    if (L.colors) {
      cloud->colors.resize(n);
      const char* r = base + offs[static_cast<int>(Role::kRed)];
      const char* g = base + offs[static_cast<int>(Role::kGreen)];
      const char* b = base + offs[static_cast<int>(Role::kBlue)];
      for (std::size_t i = 0; i < n; ++i) {
        const std::size_t o = i * stride;
        cloud->colors[i] = Rgb{static_cast<std::uint8_t>(r[o]), static_cast<std::uint8_t>(g[o]),
                               static_cast<std::uint8_t>(b[o])};
      }
    }
    if (L.labels) {
      cloud->labels.resize(n);
      const CoordSource l = src(Role::kLabel);
      for (std::size_t i = 0; i < n; ++i) {
        const std::int64_t x = LoadAsInt(l.base + i * stride, l.type, swap);
        if (x < INT32_MIN || x > INT32_MAX) return PlyLabelRange(name, i, x);
        cloud->labels[i] = static_cast<std::int32_t>(x);
      }
    }
    *pos += n * stride;
    return absl::OkStatus();
  }

  // Variable-size vertices (a list property): walk each instance.
  cloud->points.reserve(n);
  if (L.colors) cloud->colors.reserve(n);
  if (L.labels) cloud->labels.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    float xyz[3] = {0, 0, 0};
    Rgb rgb = {0, 0, 0};
    std::int32_t label = 0;
    for (std::size_t k = 0; k < v.props.size(); ++k) {
      const PlyProperty& p = v.props[k];
      const std::size_t head = ScalarSize(p.is_list ? p.count_type : p.type);
      if (body.size() - *pos < head) {
        return Bad(name, "PLY binary payload truncated at vertex ", i, " of ", n, " (property '",
                   p.name, "')");
      }
      const char* at = body.data() + *pos;
      *pos += head;
      if (p.is_list) {
        const std::int64_t cnt = LoadAsInt(at, p.count_type, swap);
        if (cnt < 0) {
          return Bad(name, "PLY vertex ", i, ": list '", p.name, "' has negative length ", cnt);
        }
        const std::size_t item = ScalarSize(p.type);
        if (static_cast<std::uint64_t>(cnt) > (body.size() - *pos) / item) {
          return Bad(name, "PLY binary payload truncated at vertex ", i, ": list '", p.name,
                     "' of ", cnt, " items runs past the end of the file");
        }
        *pos += static_cast<std::size_t>(cnt) * item;
        continue;
      }
      switch (L.roles[k]) {
        case Role::kX:
        case Role::kY:
        case Role::kZ:
          xyz[static_cast<int>(L.roles[k]) - static_cast<int>(Role::kX)] =
              ToFloat(LoadAsDouble(at, p.type, swap));
          break;
        case Role::kRed:
          rgb.r = static_cast<std::uint8_t>(*at);
          break;
        case Role::kGreen:
          rgb.g = static_cast<std::uint8_t>(*at);
          break;
        case Role::kBlue:
          rgb.b = static_cast<std::uint8_t>(*at);
          break;
        case Role::kLabel: {
          const std::int64_t x = LoadAsInt(at, p.type, swap);
          if (x < INT32_MIN || x > INT32_MAX) return PlyLabelRange(name, i, x);
          label = static_cast<std::int32_t>(x);
          break;
        }
        case Role::kSkip:
          break;
      }
    }
    cloud->points.emplace_back(xyz[0], xyz[1], xyz[2]);
    if (L.colors) cloud->colors.push_back(rgb);
    if (L.labels) cloud->labels.push_back(label);
  }
  return absl::OkStatus();
}

// Parses one ASCII element instance (one line). `on_value(k, token)` is called for every scalar
// property and returns an error status or OK; list items are checked to be numbers and skipped.
template <typename OnValue>
absl::Status ParseAsciiInstance(absl::string_view name, const PlyElement& e, std::uint64_t index,
                                absl::string_view line, std::int64_t ln, OnValue on_value) {
  Tokenizer tok(line);
  absl::string_view t;
  auto missing = [&](const PlyProperty& p) {
    return Bad(name, "PLY line ", ln, ": ", e.name, " ", index,
               " has too few values (nothing for property '", p.name, "')");
  };
  for (std::size_t k = 0; k < e.props.size(); ++k) {
    const PlyProperty& p = e.props[k];
    if (!tok.Next(&t)) return missing(p);
    if (!p.is_list) {
      if (absl::Status s = on_value(k, t); !s.ok()) return s;
      continue;
    }
    std::int64_t n = 0;
    if (!ParseInt(t, &n) || n < 0 || !FitsInteger(n, p.count_type)) {
      return Bad(name, "PLY line ", ln, ": ", e.name, " ", index, ": list '", p.name, "' length ",
                 Quote(t), " is not a valid ", ScalarName(p.count_type));
    }
    for (std::int64_t j = 0; j < n; ++j) {
      if (!tok.Next(&t)) return missing(p);
      double d;
      if (!ParseReal<double>(t, &d)) {
        return Bad(name, "PLY line ", ln, ": ", e.name, " ", index, ": list '", p.name, "' item ",
                   j, " is not a number: ", Quote(t));
      }
    }
  }
  if (tok.Next(&t)) {
    return Bad(name, "PLY line ", ln, ": ", e.name, " ", index, " has more values than its ",
               e.props.size(), " properties (extra ", Quote(t), ")");
  }
  return absl::OkStatus();
}

absl::Status NotANumber(absl::string_view name, std::int64_t ln, absl::string_view elem,
                        std::uint64_t index, const PlyProperty& p, absl::string_view t) {
  return Bad(name, "PLY line ", ln, ": ", elem, " ", index, " property '", p.name, "' (",
             ScalarName(p.type), ") is not a valid number: ", Quote(t));
}

absl::Status ReadAsciiPlyBody(absl::string_view name, const PlyHeader& h, const VertexLayout& L,
                              absl::string_view bytes, PointCloud* cloud) {
  LineCursor cur(bytes, h.body_offset, h.header_lines);
  absl::string_view line;
  for (const PlyElement& e : h.elements) {
    const bool is_vertex = e.name == "vertex";
    if (is_vertex) {
      // Each ASCII vertex takes at least two bytes per property, which bounds the reservation
      // even when the header lies about the count.
      const std::size_t cap = (bytes.size() - h.body_offset) / (2 * e.props.size()) + 1;
      const std::size_t n = std::min<std::size_t>(static_cast<std::size_t>(e.count), cap);
      cloud->points.reserve(n);
      if (L.colors) cloud->colors.reserve(n);
      if (L.labels) cloud->labels.reserve(n);
    }
    for (std::uint64_t i = 0; i < e.count; ++i) {
      if (!cur.NextNonBlank(&line)) {
        return Bad(name, "PLY ascii body truncated: element '", e.name, "' declares ", e.count,
                   " lines but the file ends after ", i);
      }
      const std::int64_t ln = cur.line_number();
      if (!is_vertex) {
        absl::Status s = ParseAsciiInstance(
            name, e, i, line, ln, [&](std::size_t k, absl::string_view t) -> absl::Status {
              double d;
              if (!ParseReal<double>(t, &d)) return NotANumber(name, ln, e.name, i, e.props[k], t);
              return absl::OkStatus();
            });
        if (!s.ok()) return s;
        continue;
      }
      float xyz[3] = {0, 0, 0};
      Rgb rgb = {0, 0, 0};
      std::int32_t label = 0;
      absl::Status s = ParseAsciiInstance(
          name, e, i, line, ln, [&](std::size_t k, absl::string_view t) -> absl::Status {
            const PlyProperty& p = e.props[k];
            const Role r = L.roles[k];
            if (r == Role::kX || r == Role::kY || r == Role::kZ) {
              if (!ParseCoord(t, p.type, &xyz[static_cast<int>(r) - static_cast<int>(Role::kX)])) {
                return NotANumber(name, ln, e.name, i, p, t);
              }
              return absl::OkStatus();
            }
            if (r == Role::kSkip) {
              double d;
              if (!ParseReal<double>(t, &d)) return NotANumber(name, ln, e.name, i, p, t);
              return absl::OkStatus();
            }
            std::int64_t v = 0;
            if (!ParseInt(t, &v) || !FitsInteger(v, p.type)) {
              return NotANumber(name, ln, e.name, i, p, t);
            }
            if (r == Role::kLabel) {
              if (v < INT32_MIN || v > INT32_MAX) return PlyLabelRange(name, i, v);
              label = static_cast<std::int32_t>(v);
            } else {
              const auto c = static_cast<std::uint8_t>(v);
              (r == Role::kRed ? rgb.r : r == Role::kGreen ? rgb.g : rgb.b) = c;
            }
            return absl::OkStatus();
          });
      if (!s.ok()) return s;
      cloud->points.emplace_back(xyz[0], xyz[1], xyz[2]);
      if (L.colors) cloud->colors.push_back(rgb);
      if (L.labels) cloud->labels.push_back(label);
    }
  }
  if (cur.NextNonBlank(&line)) {
    return Bad(name, "PLY ascii body has more lines than the header declares (line ",
               cur.line_number(), ": ", Quote(line), ")");
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status ParsePly(absl::string_view bytes, absl::string_view name,
                      const CloudReadOptions& options, PointCloud* cloud, CloudReadReport* report) {
  absl::StatusOr<PlyHeader> header = ParsePlyHeader(bytes, name);
  if (!header.ok()) return header.status();
  const PlyHeader& h = *header;
  report->encoding = std::string(PlyEncodingName(h.encoding));

  const PlyElement* vertex = nullptr;
  for (const PlyElement& e : h.elements) {
    if (e.name == "vertex") vertex = &e;
  }
  if (vertex == nullptr) return Bad(name, "PLY header has no 'element vertex'");
  report->declared_points = static_cast<std::size_t>(
      std::min<std::uint64_t>(vertex->count, std::numeric_limits<std::size_t>::max()));
  if (absl::Status s = CheckDeclaredCount(name, "PLY 'element vertex'", vertex->count, options);
      !s.ok()) {
    return s;
  }
  absl::StatusOr<VertexLayout> layout = MakeVertexLayout(*vertex, name);
  if (!layout.ok()) return layout.status();

  if (h.encoding == PlyEncoding::kAscii) return ReadAsciiPlyBody(name, h, *layout, bytes, cloud);

  const bool swap = (h.encoding == PlyEncoding::kBinaryBig) != HostIsBigEndian();
  const absl::string_view body = bytes;
  std::size_t pos = h.body_offset;
  for (const PlyElement& e : h.elements) {
    absl::Status s = &e == vertex ? ReadBinaryVertices(name, e, *layout, body, swap, &pos, cloud)
                                  : SkipBinaryElement(name, e, body, swap, &pos);
    if (!s.ok()) return s;
  }
  if (!OnlyWhitespace(body.substr(pos))) {
    return Bad(name, "PLY binary payload has ", body.size() - pos,
               " bytes after the declared elements; the declared counts (vertex ", vertex->count,
               ") do not match the payload");
  }
  return absl::OkStatus();
}

}  // namespace inkcell::cloud_io_internal
