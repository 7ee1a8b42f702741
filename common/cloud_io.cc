#include "common/cloud_io.h"

#include <algorithm>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <system_error>
#include <type_traits>
#include <utility>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/file_util.h"
#include "lzf.h"

namespace inkcell {
namespace {

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

// Every message starts with the file name so a batch log can be read without context.
template <typename... Args>
absl::Status Bad(absl::string_view name, const Args&... args) {
  return absl::InvalidArgumentError(absl::StrCat(name, ": ", args...));
}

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

// A token or line quoted in a message: escaped (binary garbage stays printable) and shortened;
// only its length when content must not be quoted (a daemon reading a file a client named).
std::string Quote(absl::string_view s) {
  if (!t_quote_content) return absl::StrCat("<", s.size(), " bytes, not shown>");
  constexpr std::size_t kMax = 48;
  std::string out = absl::StrCat("'", absl::CHexEscape(s.substr(0, kMax)), "'");
  if (s.size() > kMax) out += "...";
  return out;
}

// ---------------------------------------------------------------------------------------------
// Scalars in binary payloads
// ---------------------------------------------------------------------------------------------

enum class Scalar : std::uint8_t {
  kInt8,
  kUint8,
  kInt16,
  kUint16,
  kInt32,
  kUint32,
  kFloat32,
  kFloat64
};

std::size_t ScalarSize(Scalar t) {
  switch (t) {
    case Scalar::kInt8:
    case Scalar::kUint8:
      return 1;
    case Scalar::kInt16:
    case Scalar::kUint16:
      return 2;
    case Scalar::kInt32:
    case Scalar::kUint32:
    case Scalar::kFloat32:
      return 4;
    case Scalar::kFloat64:
      return 8;
  }
  return 1;
}

bool IsInteger(Scalar t) { return t != Scalar::kFloat32 && t != Scalar::kFloat64; }

absl::string_view ScalarName(Scalar t) {
  switch (t) {
    case Scalar::kInt8:
      return "char";
    case Scalar::kUint8:
      return "uchar";
    case Scalar::kInt16:
      return "short";
    case Scalar::kUint16:
      return "ushort";
    case Scalar::kInt32:
      return "int";
    case Scalar::kUint32:
      return "uint";
    case Scalar::kFloat32:
      return "float";
    case Scalar::kFloat64:
      return "double";
  }
  return "?";
}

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

// Unaligned, endian-aware loads: memcpy into an unsigned integer, optionally byte-swap, bit_cast.
template <typename U>
U LoadBits(const char* p, bool swap) {
  U u;
  std::memcpy(&u, p, sizeof(U));
  if (swap) {
    if constexpr (sizeof(U) == 2) u = __builtin_bswap16(u);
    if constexpr (sizeof(U) == 4) u = __builtin_bswap32(u);
    if constexpr (sizeof(U) == 8) u = __builtin_bswap64(u);
  }
  return u;
}

template <typename T>
T Load(const char* p, bool swap) {
  if constexpr (sizeof(T) == 1) {
    T v;
    std::memcpy(&v, p, 1);
    return v;
  } else if constexpr (sizeof(T) == 2) {
    return std::bit_cast<T>(LoadBits<std::uint16_t>(p, swap));
  } else if constexpr (sizeof(T) == 4) {
    return std::bit_cast<T>(LoadBits<std::uint32_t>(p, swap));
  } else {
    return std::bit_cast<T>(LoadBits<std::uint64_t>(p, swap));
  }
}

double LoadAsDouble(const char* p, Scalar t, bool swap) {
  switch (t) {
    case Scalar::kInt8:
      return Load<std::int8_t>(p, swap);
    case Scalar::kUint8:
      return Load<std::uint8_t>(p, swap);
    case Scalar::kInt16:
      return Load<std::int16_t>(p, swap);
    case Scalar::kUint16:
      return Load<std::uint16_t>(p, swap);
    case Scalar::kInt32:
      return Load<std::int32_t>(p, swap);
    case Scalar::kUint32:
      return Load<std::uint32_t>(p, swap);
    case Scalar::kFloat32:
      return Load<float>(p, swap);
    case Scalar::kFloat64:
      return Load<double>(p, swap);
  }
  return 0.0;
}

// Integer types only (list counts, labels).
std::int64_t LoadAsInt(const char* p, Scalar t, bool swap) {
  switch (t) {
    case Scalar::kInt8:
      return Load<std::int8_t>(p, swap);
    case Scalar::kUint8:
      return Load<std::uint8_t>(p, swap);
    case Scalar::kInt16:
      return Load<std::int16_t>(p, swap);
    case Scalar::kUint16:
      return Load<std::uint16_t>(p, swap);
    case Scalar::kInt32:
      return Load<std::int32_t>(p, swap);
    case Scalar::kUint32:
      return Load<std::uint32_t>(p, swap);
    case Scalar::kFloat32:
    case Scalar::kFloat64:
      break;
  }
  return 0;
}

// Where one coordinate lives in a binary payload: element i is at base + i * stride.
struct CoordSource {
  const char* base;
  std::size_t stride;
  Scalar type;
};

// Doubles beyond float range become ±inf on purpose: the non-finite policy then applies.
float ToFloat(double v) {
  if (std::isnan(v)) return std::numeric_limits<float>::quiet_NaN();
  if (v > std::numeric_limits<float>::max()) return std::numeric_limits<float>::infinity();
  if (v < -std::numeric_limits<float>::max()) return -std::numeric_limits<float>::infinity();
  return static_cast<float>(v);
}

// float → float is a copy; double → float goes through ToFloat (a plain cast of an out-of-range
// double is undefined behaviour).
template <typename T>
float Narrow(T v) {
  if constexpr (std::is_same_v<T, float>) {
    return v;
  } else {
    return ToFloat(static_cast<double>(v));
  }
}

template <typename T>
void ExtractTyped(const CoordSource (&src)[3], std::size_t n, bool swap, Eigen::Vector3f* out) {
  for (std::size_t i = 0; i < n; ++i) {
    out[i] = Eigen::Vector3f(Narrow(Load<T>(src[0].base + i * src[0].stride, swap)),
                             Narrow(Load<T>(src[1].base + i * src[1].stride, swap)),
                             Narrow(Load<T>(src[2].base + i * src[2].stride, swap)));
  }
}

// Hot loop of every binary reader; the typed paths let the compiler turn the memcpys into loads.
void ExtractCoords(const CoordSource (&src)[3], std::size_t n, bool swap, Eigen::Vector3f* out) {
  const Scalar t = src[0].type;
  if (src[1].type == t && src[2].type == t) {
    if (t == Scalar::kFloat32) return ExtractTyped<float>(src, n, swap, out);
    if (t == Scalar::kFloat64) return ExtractTyped<double>(src, n, swap, out);
  }
  for (std::size_t i = 0; i < n; ++i) {
    out[i] =
        Eigen::Vector3f(ToFloat(LoadAsDouble(src[0].base + i * src[0].stride, src[0].type, swap)),
                        ToFloat(LoadAsDouble(src[1].base + i * src[1].stride, src[1].type, swap)),
                        ToFloat(LoadAsDouble(src[2].base + i * src[2].stride, src[2].type, swap)));
  }
}

bool HostIsBigEndian() { return std::endian::native == std::endian::big; }

// ---------------------------------------------------------------------------------------------
// Text: lines, tokens, numbers
// ---------------------------------------------------------------------------------------------

// Iterates '\n'-terminated lines (a trailing '\r' is removed) and tracks 1-based line numbers.
class LineCursor {
 public:
  LineCursor(absl::string_view data, std::size_t pos, std::int64_t line_before)
      : data_(data), pos_(pos), line_(line_before) {}

  bool Next(absl::string_view* line) {
    if (pos_ >= data_.size()) return false;
    const char* begin = data_.data() + pos_;
    const void* nl = std::memchr(begin, '\n', data_.size() - pos_);
    std::size_t len =
        nl ? static_cast<std::size_t>(static_cast<const char*>(nl) - begin) : data_.size() - pos_;
    pos_ += len + (nl ? 1 : 0);
    if (len > 0 && begin[len - 1] == '\r') --len;
    *line = absl::string_view(begin, len);
    ++line_;
    return true;
  }

  // Next line that is not blank (whitespace only).
  bool NextNonBlank(absl::string_view* line) {
    while (Next(line)) {
      if (!absl::StripAsciiWhitespace(*line).empty()) return true;
    }
    return false;
  }

  std::size_t pos() const { return pos_; }
  std::int64_t line_number() const { return line_; }

 private:
  absl::string_view data_;
  std::size_t pos_;
  std::int64_t line_;
};

// Splits a line into tokens separated by blanks (and commas when `commas`).
class Tokenizer {
 public:
  explicit Tokenizer(absl::string_view line, bool commas = false) : s_(line), commas_(commas) {}

  bool Next(absl::string_view* tok) {
    while (i_ < s_.size() && IsSep(s_[i_])) ++i_;
    if (i_ >= s_.size()) return false;
    const std::size_t start = i_;
    while (i_ < s_.size() && !IsSep(s_[i_])) ++i_;
    *tok = s_.substr(start, i_ - start);
    return true;
  }

 private:
  bool IsSep(char c) const {
    return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f' || (commas_ && c == ',');
  }
  absl::string_view s_;
  bool commas_;
  std::size_t i_ = 0;
};

std::vector<absl::string_view> SplitTokens(absl::string_view line) {
  std::vector<absl::string_view> out;
  Tokenizer tok(line);
  absl::string_view t;
  while (tok.Next(&t)) out.push_back(t);
  return out;
}

// Parses a whole token as a real number ("nan"/"inf" accepted: the policy decides later).
// Values outside the type's range become ±inf or 0 (strtod semantics) rather than errors.
template <typename T>
bool ParseReal(absl::string_view tok, T* out) {
  if (!tok.empty() && tok[0] == '+') {
    tok.remove_prefix(1);
    if (tok.empty() || tok[0] == '+' || tok[0] == '-') return false;
  }
  if (tok.empty()) return false;
  const char* end = tok.data() + tok.size();
  const auto [ptr, ec] = std::from_chars(tok.data(), end, *out);
  if (ptr != end) return false;
  if (ec == std::errc::result_out_of_range) {
    const std::string copy(tok);
    char* e = nullptr;
    if constexpr (std::is_same_v<T, float>) {
      *out = std::strtof(copy.c_str(), &e);
    } else {
      *out = std::strtod(copy.c_str(), &e);
    }
    return e == copy.c_str() + copy.size();
  }
  return ec == std::errc();
}

bool ParseInt(absl::string_view tok, std::int64_t* out) {
  if (!tok.empty() && tok[0] == '+') {
    tok.remove_prefix(1);
    if (tok.empty() || tok[0] == '-') return false;
  }
  if (tok.empty()) return false;
  const char* end = tok.data() + tok.size();
  const auto [ptr, ec] = std::from_chars(tok.data(), end, *out);
  return ec == std::errc() && ptr == end;
}

// Non-negative counts in headers; no sign, no exponent, no overflow.
bool ParseCount(absl::string_view tok, std::uint64_t* out) {
  if (tok.empty() || tok[0] == '-' || tok[0] == '+') return false;
  const char* end = tok.data() + tok.size();
  const auto [ptr, ec] = std::from_chars(tok.data(), end, *out);
  return ec == std::errc() && ptr == end;
}

// Range of an integer type, for ASCII values that must fit it.
bool FitsInteger(std::int64_t v, Scalar t) {
  switch (t) {
    case Scalar::kInt8:
      return v >= INT8_MIN && v <= INT8_MAX;
    case Scalar::kUint8:
      return v >= 0 && v <= UINT8_MAX;
    case Scalar::kInt16:
      return v >= INT16_MIN && v <= INT16_MAX;
    case Scalar::kUint16:
      return v >= 0 && v <= UINT16_MAX;
    case Scalar::kInt32:
      return v >= INT32_MIN && v <= INT32_MAX;
    case Scalar::kUint32:
      return v >= 0 && v <= UINT32_MAX;
    case Scalar::kFloat32:
    case Scalar::kFloat64:
      return true;
  }
  return false;
}

// Parses a coordinate token of the declared type into a float.
bool ParseCoord(absl::string_view tok, Scalar t, float* out) {
  if (t == Scalar::kFloat32) return ParseReal<float>(tok, out);
  double d;
  if (!ParseReal<double>(tok, &d)) return false;
  *out = ToFloat(d);
  return true;
}

// Only spaces between the payload's end and the end of the file are tolerated (e.g. a newline
// some tool appended); anything else means the header's count does not describe the payload.
bool OnlyWhitespace(absl::string_view s) {
  return std::all_of(s.begin(), s.end(), [](char c) { return absl::ascii_isspace(c); });
}

// ---------------------------------------------------------------------------------------------
// Shared tail: non-finite policy and count checks
// ---------------------------------------------------------------------------------------------

absl::Status CheckDeclaredCount(absl::string_view name, absl::string_view what, std::uint64_t count,
                                const CloudReadOptions& options) {
  if (count == 0) return Bad(name, what, " declares 0 points; a cloud needs at least one point");
  if (count > options.max_points) {
    return Bad(name, what, " declares ", count,
               " points, above the limit max_points=", options.max_points);
  }
  return absl::OkStatus();
}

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

// ---------------------------------------------------------------------------------------------
// PLY
// ---------------------------------------------------------------------------------------------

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

// ---------------------------------------------------------------------------------------------
// PCD
// ---------------------------------------------------------------------------------------------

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

// Why liblzf refused an LZF block, and where: liblzf only reports E2BIG or EINVAL, so this walks
// the control bytes (no copying) to name the offset and the fault. Control byte c: c < 32 is a
// literal run of c + 1 bytes; otherwise a back-reference of length (c >> 5) + 2 (7 means "add the
// next byte") at distance ((c & 31) << 8 | next byte) + 1 behind the output position.
std::string LzfFault(absl::string_view in, std::size_t out_len, std::size_t* at) {
  std::size_t ip = 0;
  std::size_t op = 0;
  while (ip < in.size()) {
    *at = ip;
    const unsigned ctrl = static_cast<unsigned char>(in[ip++]);
    if (ctrl < 32) {
      const std::size_t len = ctrl + 1;
      if (in.size() - ip < len) return "literal run past the end of the compressed block";
      if (out_len - op < len) return "output longer than the declared uncompressed size";
      ip += len;
      op += len;
      continue;
    }
    std::size_t len = ctrl >> 5;
    std::size_t dist = (ctrl & 0x1f) << 8;
    if (len == 7) {
      if (ip >= in.size()) return "back-reference length past the end of the block";
      len += static_cast<unsigned char>(in[ip++]);
    }
    if (ip >= in.size()) return "back-reference distance past the end of the block";
    dist += static_cast<unsigned char>(in[ip++]);
    len += 2;
    if (dist + 1 > op) {
      return absl::StrCat("back-reference ", dist + 1, " bytes back from output offset ", op,
                          " points before the start of the output");
    }
    if (out_len - op < len) return "output longer than the declared uncompressed size";
    op += len;
  }
  *at = in.size();
  return "";
}

// Decompresses one LZF block (PCL writes binary_compressed with the same format as liblzf) with
// liblzf into out[0, out_len); the output must fill out_len exactly.
absl::Status LzfDecompress(absl::string_view in, char* out, std::size_t out_len,
                           absl::string_view name) {
  // liblzf reads a control byte before any check, so an empty block must not reach it. Sizes
  // come from the 32-bit size prefix and fit its unsigned int.
  std::size_t got = 0;
  if (!in.empty()) {
    errno = 0;
    got = lzf_decompress(in.data(), static_cast<unsigned>(in.size()), out,
                         static_cast<unsigned>(out_len));
    if (got == 0) {  // a non-empty block always yields at least one byte
      const int err = errno;
      std::size_t at = 0;
      std::string fault = LzfFault(in, out_len, &at);
      if (fault.empty()) {
        fault = err == E2BIG ? "output longer than the declared uncompressed size"
                             : absl::StrCat("refused by liblzf (", std::strerror(err), ")");
      }
      return Bad(name, "PCD binary_compressed data is corrupt at compressed offset ", at, ": ",
                 fault);
    }
  }
  if (got != out_len) {
    return Bad(name, "PCD binary_compressed data decompresses to ", got,
               " bytes but the header declares ", out_len);
  }
  return absl::OkStatus();
}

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

// ---------------------------------------------------------------------------------------------
// XYZ text
// ---------------------------------------------------------------------------------------------

absl::Status ParseXyz(absl::string_view bytes, absl::string_view name,
                      const CloudReadOptions& options, PointCloud* cloud, CloudReadReport* report) {
  report->encoding = "ascii";
  std::size_t start = 0;
  if (absl::StartsWith(bytes, "\xEF\xBB\xBF")) start = 3;  // UTF-8 BOM from spreadsheet exports
  const std::size_t lines =
      static_cast<std::size_t>(std::count(bytes.begin(), bytes.end(), '\n')) + 1;
  cloud->points.reserve(std::min(lines, options.max_points));
  LineCursor cur(bytes, start, 0);
  absl::string_view line;
  while (cur.Next(&line)) {
    const absl::string_view s = absl::StripLeadingAsciiWhitespace(line);
    if (s.empty() || s[0] == '#') continue;
    const std::int64_t ln = cur.line_number();
    if (cloud->points.size() == options.max_points) {
      return Bad(name, "XYZ has more than max_points=", options.max_points, " points (line ", ln,
                 ")");
    }
    Tokenizer tok(s, /*commas=*/true);
    absl::string_view t[3];
    int cols = 0;
    while (cols < 3 && tok.Next(&t[cols])) ++cols;
    if (cols < 3) {
      return Bad(name, "XYZ line ", ln, " has ", cols, " column", cols == 1 ? "" : "s",
                 ", need at least 3 (x y z): ", Quote(line));
    }
    float xyz[3];
    for (int c = 0; c < 3; ++c) {
      if (!ParseReal<float>(t[c], &xyz[c])) {
        return Bad(name, "XYZ line ", ln, " column ", c + 1, " (",
                   absl::string_view("xyz").substr(c, 1), ") is not a number: ", Quote(t[c]));
      }
    }
    cloud->points.emplace_back(xyz[0], xyz[1], xyz[2]);
  }
  report->declared_points = cloud->points.size();
  if (cloud->points.empty()) {
    return Bad(name, "XYZ has no points (", cur.line_number(),
               " lines, all blank or '#' comments)");
  }
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------------
// Format detection
// ---------------------------------------------------------------------------------------------

bool LooksLikePcd(absl::string_view bytes) {
  LineCursor cur(bytes, 0, 0);
  absl::string_view line;
  for (int i = 0; i < 64 && cur.Next(&line); ++i) {
    const absl::string_view s = absl::StripLeadingAsciiWhitespace(line);
    if (s.empty()) continue;
    if (absl::StartsWith(s, "# .PCD")) return true;
    if (s[0] == '#') continue;
    return absl::StartsWith(s, "VERSION") || absl::StartsWith(s, "FIELDS");
  }
  return false;
}

// Text files have no NUL and few control bytes; a scan of the first 4 KiB is enough to tell.
bool LooksBinary(absl::string_view bytes) {
  const absl::string_view head = bytes.substr(0, 4096);
  return std::any_of(head.begin(), head.end(), [](char c) {
    const auto u = static_cast<unsigned char>(c);
    return u < 0x20 && c != '\n' && c != '\r' && c != '\t' && c != '\f' && c != '\v';
  });
}

absl::StatusOr<CloudFormat> DetectFormat(absl::string_view bytes, absl::string_view name_hint,
                                         absl::string_view name) {
  if (absl::StartsWith(bytes, "ply") &&
      (bytes.size() == 3 || bytes[3] == '\n' || bytes[3] == '\r' || bytes[3] == ' ')) {
    return CloudFormat::kPly;
  }
  if (LooksLikePcd(bytes)) return CloudFormat::kPcd;
  // Extension of the last path component only ("/data/v1.2/scan" has none).
  const std::size_t slash = name_hint.find_last_of('/');
  const absl::string_view base =
      slash == absl::string_view::npos ? name_hint : name_hint.substr(slash + 1);
  const std::size_t dot = base.find_last_of('.');
  const std::string ext =
      dot == absl::string_view::npos ? std::string() : absl::AsciiStrToLower(base.substr(dot));
  if (ext == ".ply") return CloudFormat::kPly;
  if (ext == ".pcd") return CloudFormat::kPcd;
  if (ext == ".xyz" || ext == ".txt" || ext == ".csv" || ext == ".asc") return CloudFormat::kXyz;
  if (!ext.empty()) {
    return Bad(name, "unknown point cloud format: content is neither PLY nor PCD and extension '",
               ext, "' is not one of .ply .pcd .xyz .txt .csv .asc");
  }
  if (LooksBinary(bytes)) {
    return Bad(name,
               "unknown point cloud format: binary content that is neither PLY nor PCD "
               "(and not XYZ text)");
  }
  return CloudFormat::kXyz;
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
  const QuoteContentScope quote_scope(options.quote_content);

  CloudFormat format = options.format;
  if (format == CloudFormat::kAuto) {
    absl::StatusOr<CloudFormat> detected = DetectFormat(bytes, name_hint, name);
    if (!detected.ok()) return detected.status();
    format = *detected;
  }
  rep.format = format;

  PointCloud cloud;
  absl::Status s;
  switch (format) {
    case CloudFormat::kPly:
      s = ParsePly(bytes, name, options, &cloud, &rep);
      break;
    case CloudFormat::kPcd:
      s = ParsePcd(bytes, name, options, &cloud, &rep);
      break;
    case CloudFormat::kXyz:
      s = ParseXyz(bytes, name, options, &cloud, &rep);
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
  absl::StatusOr<std::string> bytes = ReadFileToString(path);
  if (!bytes.ok()) return bytes.status();
  return ParsePointCloud(*bytes, options, path, report);
}

absl::Status WritePly(const std::string& path, const PointCloud& cloud,
                      const PlyWriteOptions& options) {
  const std::size_t n = cloud.size();
  if (!cloud.colors.empty() && cloud.colors.size() != n) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": cloud has ", cloud.colors.size(), " colours for ", n, " points"));
  }
  if (!cloud.labels.empty() && cloud.labels.size() != n) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": cloud has ", cloud.labels.size(), " labels for ", n, " points"));
  }
  const bool colors = options.write_colors && cloud.has_colors();
  const bool labels = options.write_labels && cloud.has_labels();
  std::string out =
      absl::StrCat("ply\nformat binary_little_endian 1.0\ncomment inkcell\n", "element vertex ", n,
                   "\nproperty float x\nproperty float y\nproperty float z\n");
  if (colors) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (labels) out += "property int label\n";
  out += "end_header\n";
  const std::size_t stride = 12 + (colors ? 3 : 0) + (labels ? 4 : 0);
  const std::size_t header = out.size();
  out.resize(header + n * stride);
  char* p = out.data() + header;
  const bool swap = HostIsBigEndian();
  auto put32 = [&](std::uint32_t u) {
    if (swap) u = __builtin_bswap32(u);
    std::memcpy(p, &u, 4);
    p += 4;
  };
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& q = cloud.points[i];
    put32(std::bit_cast<std::uint32_t>(q.x()));
    put32(std::bit_cast<std::uint32_t>(q.y()));
    put32(std::bit_cast<std::uint32_t>(q.z()));
    if (colors) {
      p[0] = cloud.colors[i].r;
      p[1] = cloud.colors[i].g;
      p[2] = cloud.colors[i].b;
      p += 3;
    }
    if (labels) put32(std::bit_cast<std::uint32_t>(cloud.labels[i]));
  }
  return WriteFileAtomic(path, out);
}

}  // namespace inkcell
