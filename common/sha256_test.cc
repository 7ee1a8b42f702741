#include "common/sha256.h"

#include <string>
#include <utility>

#include "gtest/gtest.h"

namespace inkcell {
namespace {

// FIPS 180-4 / NIST CAVP test vectors.
TEST(Sha256Test, KnownVectors) {
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  EXPECT_EQ(Sha256Hex(std::string(1'000'000, 'a')),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

// Padding edge cases: 55, 56, 63, 64 bytes cross the one/two-block boundary.
TEST(Sha256Test, IncrementalEqualsOneShotAtEveryBoundary) {
  std::string data;
  for (int i = 0; i < 300; ++i) data.push_back(static_cast<char>((i * 37) & 0xff));
  for (std::size_t len : {0, 1, 55, 56, 63, 64, 65, 127, 128, 300}) {
    const std::string msg = data.substr(0, len);
    const std::string one = Sha256Hex(msg);
    for (std::size_t step : {1, 3, 64, 100}) {
      Sha256 h;
      for (std::size_t i = 0; i < msg.size(); i += step) h.Update(msg.substr(i, step));
      EXPECT_EQ(h.HexDigest(), one) << "len " << len << " step " << step;
    }
  }
  EXPECT_EQ(Sha256Hex(std::string(64, 'a')),
            "ffe054fe7ae0cb6dc65c3af9b61d5209f439851db43d0ba5997337df154668eb");
}

// The NIST vectors fed in uneven pieces, as a chunked upload arrives.
TEST(Sha256Test, StreamedInPiecesMatchesNistVectors) {
  Sha256 abc;
  abc.Update("a");
  abc.Update("");
  abc.Update("bc");
  EXPECT_EQ(abc.HexDigest(), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");

  // The 448-bit message: its padding needs a second block.
  const std::string m448 = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
  Sha256 h448;
  for (std::size_t i = 0; i < m448.size(); i += 7) h448.Update(m448.substr(i, 7));
  EXPECT_EQ(h448.HexDigest(), "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");

  // The 896-bit message of FIPS 180-4's examples, in chunks of 1, 2, 3, ... bytes.
  const std::string m896 =
      "abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmnoijklmnopjklmnopqklmnopqrlmn"
      "opqrsmnopqrstnopqrstu";
  Sha256 h896;
  for (std::size_t i = 0, step = 1; i < m896.size(); i += step, ++step) {
    h896.Update(m896.substr(i, step));
  }
  EXPECT_EQ(h896.HexDigest(), "cf5b16a778af8380036ce59e7b0492370b249b11e8f07a51afac45037afee9d1");

  // A million 'a' in 1000 chunks of 1000.
  Sha256 million;
  const std::string chunk(1000, 'a');
  for (int i = 0; i < 1000; ++i) million.Update(chunk);
  EXPECT_EQ(million.HexDigest(),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

// A moved-from hasher's state goes with it (the upload session keeps one as a member).
TEST(Sha256Test, MoveKeepsState) {
  Sha256 a;
  a.Update("ab");
  Sha256 b = std::move(a);
  b.Update("c");
  EXPECT_EQ(b.HexDigest(), Sha256Hex("abc"));
}

TEST(Sha256Test, IsSha256Hex) {
  EXPECT_TRUE(IsSha256Hex(Sha256Hex("x")));
  EXPECT_FALSE(IsSha256Hex("abc"));
  EXPECT_FALSE(IsSha256Hex(std::string(64, 'A')));
}

}  // namespace
}  // namespace inkcell
