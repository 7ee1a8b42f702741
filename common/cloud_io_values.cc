// Shared by the readers: scalar names, the coordinate extraction of binary payloads, and the
// token and count parsing of text headers (cloud_io_internal.h).
#include <algorithm>
#include <charconv>
#include <cstdint>
#include <system_error>
#include <type_traits>
#include <vector>

#include "absl/strings/ascii.h"
#include "common/cloud_io_internal.h"

namespace inkcell::cloud_io_internal {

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

namespace {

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

}  // namespace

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

std::vector<absl::string_view> SplitTokens(absl::string_view line) {
  std::vector<absl::string_view> out;
  Tokenizer tok(line);
  absl::string_view t;
  while (tok.Next(&t)) out.push_back(t);
  return out;
}

bool ParseCount(absl::string_view tok, std::uint64_t* out) {
  if (tok.empty() || tok[0] == '-' || tok[0] == '+') return false;
  const char* end = tok.data() + tok.size();
  const auto [ptr, ec] = std::from_chars(tok.data(), end, *out);
  return ec == std::errc() && ptr == end;
}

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

bool OnlyWhitespace(absl::string_view s) {
  return std::all_of(s.begin(), s.end(), [](char c) { return absl::ascii_isspace(c); });
}

}  // namespace inkcell::cloud_io_internal
