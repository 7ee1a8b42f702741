// The LZF block of a binary_compressed PCD, decoded by liblzf; a walk over the control bytes
// names the offset and the fault when liblzf refuses a block.
#include <cerrno>
#include <cstring>
#include <string>

#include "common/cloud_io_internal.h"
#include "lzf.h"

namespace inkcell::cloud_io_internal {
namespace {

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

}  // namespace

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

}  // namespace inkcell::cloud_io_internal
