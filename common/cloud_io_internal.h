// Private to the point cloud readers and writer (cloud_io*.cc): what the format files share.
// Error helpers, binary scalar loads, line and token readers, number parsing, and each format's
// entry point, called by ParsePointCloud (cloud_io.cc) after format detection.
#pragma once

#include <bit>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string>
#include <system_error>
#include <type_traits>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "common/cloud_io.h"
#include "common/point_cloud.h"

namespace inkcell::cloud_io_internal {

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

// Every message starts with the file name so a batch log can be read without context.
template <typename... Args>
absl::Status Bad(absl::string_view name, const Args&... args) {
  return absl::InvalidArgumentError(absl::StrCat(name, ": ", args...));
}

// A token or line quoted in a message: escaped (binary garbage stays printable) and shortened;
// only its length when content must not be quoted (a daemon reading a file a client named, see
// CloudReadOptions::quote_content; ParsePointCloud sets it for the thread's parse).
std::string Quote(absl::string_view s);

// INVALID_ARGUMENT when a header declares no points or more than options.max_points.
absl::Status CheckDeclaredCount(absl::string_view name, absl::string_view what, std::uint64_t count,
                                const CloudReadOptions& options);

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

inline std::size_t ScalarSize(Scalar t) {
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

inline bool IsInteger(Scalar t) { return t != Scalar::kFloat32 && t != Scalar::kFloat64; }

// The PLY name of a scalar type ("uchar", "float", ...).
absl::string_view ScalarName(Scalar t);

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

// One load of a value of type t, converted to R.
template <typename R>
R LoadAs(const char* p, Scalar t, bool swap) {
  switch (t) {
    case Scalar::kInt8:
      return static_cast<R>(Load<std::int8_t>(p, swap));
    case Scalar::kUint8:
      return static_cast<R>(Load<std::uint8_t>(p, swap));
    case Scalar::kInt16:
      return static_cast<R>(Load<std::int16_t>(p, swap));
    case Scalar::kUint16:
      return static_cast<R>(Load<std::uint16_t>(p, swap));
    case Scalar::kInt32:
      return static_cast<R>(Load<std::int32_t>(p, swap));
    case Scalar::kUint32:
      return static_cast<R>(Load<std::uint32_t>(p, swap));
    case Scalar::kFloat32:
      return static_cast<R>(Load<float>(p, swap));
    case Scalar::kFloat64:
      return static_cast<R>(Load<double>(p, swap));
  }
  return R{};
}

inline double LoadAsDouble(const char* p, Scalar t, bool swap) {
  return LoadAs<double>(p, t, swap);
}

// Integer types only (list counts, labels); 0 for a floating-point type.
inline std::int64_t LoadAsInt(const char* p, Scalar t, bool swap) {
  if (t == Scalar::kFloat32 || t == Scalar::kFloat64) return 0;
  return LoadAs<std::int64_t>(p, t, swap);
}

// Where one coordinate lives in a binary payload: element i is at base + i * stride.
struct CoordSource {
  const char* base;
  std::size_t stride;
  Scalar type;
};

// Doubles beyond float range become ±inf on purpose: the non-finite policy then applies.
inline float ToFloat(double v) {
  if (std::isnan(v)) return std::numeric_limits<float>::quiet_NaN();
  if (v > std::numeric_limits<float>::max()) return std::numeric_limits<float>::infinity();
  if (v < -std::numeric_limits<float>::max()) return -std::numeric_limits<float>::infinity();
  return static_cast<float>(v);
}

// Hot loop of every binary reader: n points whose coordinates start at src[k].base, one every
// src[k].stride bytes.
void ExtractCoords(const CoordSource (&src)[3], std::size_t n, bool swap, Eigen::Vector3f* out);

inline bool HostIsBigEndian() { return std::endian::native == std::endian::big; }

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

// The blank-separated tokens of a line.
std::vector<absl::string_view> SplitTokens(absl::string_view line);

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

inline bool ParseInt(absl::string_view tok, std::int64_t* out) {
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
bool ParseCount(absl::string_view tok, std::uint64_t* out);

// Range of an integer type, for ASCII values that must fit it.
bool FitsInteger(std::int64_t v, Scalar t);

// Parses a coordinate token of the declared type into a float.
inline bool ParseCoord(absl::string_view tok, Scalar t, float* out) {
  if (t == Scalar::kFloat32) return ParseReal<float>(tok, out);
  double d;
  if (!ParseReal<double>(tok, &d)) return false;
  *out = ToFloat(d);
  return true;
}

// Only spaces between the payload's end and the end of the file are tolerated (e.g. a newline
// some tool appended); anything else means the header's count does not describe the payload.
bool OnlyWhitespace(absl::string_view s);

// ---------------------------------------------------------------------------------------------
// The formats: each parses `bytes` into *cloud and fills the report's encoding and declared
// count; ParsePointCloud applies the non-finite policy after it.
// ---------------------------------------------------------------------------------------------

absl::Status ParsePly(absl::string_view bytes, absl::string_view name,
                      const CloudReadOptions& options, PointCloud* cloud, CloudReadReport* report);
absl::Status ParsePcd(absl::string_view bytes, absl::string_view name,
                      const CloudReadOptions& options, PointCloud* cloud, CloudReadReport* report);
absl::Status ParseXyz(absl::string_view bytes, absl::string_view name,
                      const CloudReadOptions& options, PointCloud* cloud, CloudReadReport* report);

// Decompresses one LZF block of a binary_compressed PCD (liblzf) into out[0, out_len); the
// output must fill out_len exactly. Errors name the compressed offset and the fault.
absl::Status LzfDecompress(absl::string_view in, char* out, std::size_t out_len,
                           absl::string_view name);

// kAuto's decision: PLY or PCD from the content, else from name_hint's extension, else XYZ
// text unless the content is binary.
absl::StatusOr<CloudFormat> DetectFormat(absl::string_view bytes, absl::string_view name_hint,
                                         absl::string_view name);

}  // namespace inkcell::cloud_io_internal
