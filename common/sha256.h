// SHA-256 (FIPS 180-4) through OpenSSL's EVP interface: upload checksums and content-derived ids
// (scan_result_id, plan_id). Incremental, so a streamed upload is hashed chunk by chunk.
//
//   inkcell::Sha256 h;
//   h.Update(chunk1);
//   h.Update(chunk2);
//   std::string hex = h.HexDigest();        // 64 lower-case hex characters
//   std::string one = inkcell::Sha256Hex("abc");
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "absl/strings/string_view.h"

// OpenSSL's context type, declared here so that callers do not include OpenSSL headers.
struct evp_md_ctx_st;

namespace inkcell {

/// Incremental SHA-256. Not thread-safe; one instance per stream. Movable, not copyable.
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(Sha256&&) noexcept;
  Sha256& operator=(Sha256&&) noexcept;
  /// Appends bytes to the message.
  void Update(absl::string_view bytes);
  /// Finishes the message and returns the 32-byte digest. The object must not be updated after.
  std::array<std::uint8_t, 32> Digest();
  /// Digest() as 64 lower-case hex characters.
  std::string HexDigest();

 private:
  struct CtxFree {
    void operator()(evp_md_ctx_st* ctx) const;
  };
  std::unique_ptr<evp_md_ctx_st, CtxFree> ctx_;
};

/// SHA-256 of `bytes` as 64 lower-case hex characters.
std::string Sha256Hex(absl::string_view bytes);

/// True for exactly 64 lower-case hex characters (the form Sha256::HexDigest returns).
bool IsSha256Hex(absl::string_view text);

}  // namespace inkcell
