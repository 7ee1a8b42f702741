// SHA-256 (FIPS 180-4), our own small implementation: upload checksums and content-derived ids
// (scan_result_id, plan_id). Incremental, so a streamed upload is hashed chunk by chunk.
//
//   inkcell::Sha256 h;
//   h.Update(chunk1);
//   h.Update(chunk2);
//   std::string hex = h.HexDigest();        // 64 lower-case hex characters
//   std::string one = inkcell::Sha256Hex("abc");
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>

#include "absl/strings/string_view.h"

namespace inkcell {

/// Incremental SHA-256. Not thread-safe; one instance per stream.
class Sha256 {
 public:
  Sha256();
  /// Appends bytes to the message.
  void Update(absl::string_view bytes);
  /// Finishes the message and returns the 32-byte digest. The object must not be updated after.
  std::array<std::uint8_t, 32> Digest();
  /// Digest() as 64 lower-case hex characters.
  std::string HexDigest();

 private:
  void Block(const std::uint8_t* p);
  std::array<std::uint32_t, 8> h_;
  std::array<std::uint8_t, 64> buf_{};
  std::size_t buf_len_ = 0;
  std::uint64_t total_bytes_ = 0;
};

/// SHA-256 of `bytes` as 64 lower-case hex characters.
std::string Sha256Hex(absl::string_view bytes);

/// True for exactly 64 lower-case hex characters (the form Sha256::HexDigest returns).
bool IsSha256Hex(absl::string_view text);

}  // namespace inkcell
