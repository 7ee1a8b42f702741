#include "services/motion/ethercat/frame.h"

#include <array>
#include <thread>

#include "gtest/gtest.h"
#include "services/motion/ethercat/mailbox.h"
#include "services/motion/ethercat/transport.h"

namespace inkcell::ethercat {
namespace {

Frame TwoDatagrams() {
  Frame f;
  Datagram& a = f.datagrams.emplace_back();
  a.command = Command::kBrd;
  a.index = 7;
  a.SetPhysical(0, reg::kAlStatus);
  a.data = {0x01, 0x00};
  a.wkc = 3;
  Datagram& b = f.datagrams.emplace_back();
  b.command = Command::kLrw;
  b.index = 8;
  b.address = 0x00010000;
  b.data.assign(37, 0xab);
  b.irq = 0x1234;
  b.wkc = 21;
  return f;
}

TEST(FrameTest, RoundTripKeepsEveryField) {
  const Frame f = TwoDatagrams();
  absl::StatusOr<std::vector<std::uint8_t>> bytes = EncodeFrame(f);
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  EXPECT_EQ(bytes->size(), EncodedSize(f));
  EXPECT_EQ((*bytes)[12], 0x88);
  EXPECT_EQ((*bytes)[13], 0xa4);
  // EtherCAT header: length of both datagrams, type 1.
  const std::uint16_t header = GetU16(bytes->data() + 14);
  EXPECT_EQ(header & 0x7ff, (10 + 2 + 2) + (10 + 37 + 2));
  EXPECT_EQ(header >> 12, 1);
  absl::StatusOr<Frame> back = DecodeFrame(*bytes);
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->datagrams.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const Datagram& x = f.datagrams[i];
    const Datagram& y = back->datagrams[i];
    EXPECT_EQ(x.command, y.command);
    EXPECT_EQ(x.index, y.index);
    EXPECT_EQ(x.address, y.address);
    EXPECT_EQ(x.irq, y.irq);
    EXPECT_EQ(x.data, y.data);
    EXPECT_EQ(x.wkc, y.wkc);
  }
  EXPECT_EQ(back->datagrams[0].adp(), 0);
  EXPECT_EQ(back->datagrams[0].ado(), reg::kAlStatus);
}

TEST(FrameTest, ShortFramesArePaddedAndPaddingIsIgnored) {
  Frame f;
  Datagram& d = f.datagrams.emplace_back();
  d.command = Command::kBrd;
  d.data = {0, 0};
  auto bytes = EncodeFrame(f);
  ASSERT_TRUE(bytes.ok());
  EXPECT_EQ(bytes->size(), kMinFrameBytes);
  auto back = DecodeFrame(*bytes);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->datagrams.size(), 1u);
}

TEST(FrameTest, EncodeRefusesEmptyAndOversizeFrames) {
  Frame empty;
  EXPECT_EQ(EncodeFrame(empty).status().code(), absl::StatusCode::kInvalidArgument);
  Frame big;
  big.datagrams.emplace_back().data.assign(kMaxDatagramData + 1, 0);
  auto s = EncodeFrame(big).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("exceed"), std::string::npos) << s;
  Frame max;
  max.datagrams.emplace_back().data.assign(kMaxDatagramData, 0);
  EXPECT_TRUE(EncodeFrame(max).ok());
}

struct Malformed {
  const char* name;
  void (*mutate)(std::vector<std::uint8_t>&);
  const char* message_part;
};

TEST(FrameTest, MalformedFramesAreRejectedWithAReason) {
  const Malformed cases[] = {
      {"truncated headers", [](auto& b) { b.resize(15); }, "shorter than"},
      {"wrong ethertype", [](auto& b) { b[13] = 0x00; }, "not EtherCAT"},
      {"wrong type", [](auto& b) { b[15] = static_cast<std::uint8_t>((b[15] & 0x0f) | 0x40); },
       "type 4"},
      {"length past frame", [](auto& b) { PutU16(b.data() + 14, 0x1000 | 0x7ff); }, "runs past"},
      {"length too short", [](auto& b) { PutU16(b.data() + 14, 0x1000 | 5); }, "too short"},
      {"unknown command", [](auto& b) { b[16] = 15; }, "unknown command"},
      {"datagram overruns",
       [](auto& b) { PutU16(b.data() + 16 + 6, static_cast<std::uint16_t>(0x8000 | 200)); },
       "past the EtherCAT length"},
      {"more bit but no more",
       [](auto& b) {
         // Second datagram's len field: set "more follows".
         const std::size_t second = 16 + 10 + 2 + 2;
         PutU16(b.data() + second + 6, static_cast<std::uint16_t>(0x8000 | 37));
       },
       "more follow"},
      {"no more bit but more bytes",
       [](auto& b) { PutU16(b.data() + 16 + 6, static_cast<std::uint16_t>(2)); },
       "last datagram ends"},
  };
  const auto good = EncodeFrame(TwoDatagrams());
  ASSERT_TRUE(good.ok());
  for (const Malformed& c : cases) {
    std::vector<std::uint8_t> b = *good;
    c.mutate(b);
    absl::StatusOr<Frame> r = DecodeFrame(b);
    ASSERT_FALSE(r.ok()) << c.name;
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << c.name;
    EXPECT_NE(r.status().message().find(c.message_part), std::string::npos)
        << c.name << ": " << r.status();
  }
}

TEST(FrameTest, EveryTruncationIsRejected) {
  const auto good = EncodeFrame(TwoDatagrams());
  ASSERT_TRUE(good.ok());
  for (std::size_t n = 0; n < good->size(); ++n) {
    std::vector<std::uint8_t> b(good->begin(), good->begin() + static_cast<long>(n));
    EXPECT_FALSE(DecodeFrame(b).ok()) << n;
  }
}

TEST(MailboxTest, ExpeditedDownloadRoundTrip) {
  CoeMailbox m;
  m.counter = 3;
  const std::array<std::uint8_t, 2> value = {0x0f, 0x00};
  m.sdo = SdoDownloadExpedited(obj::kControlword, 0, value);
  EXPECT_EQ(m.sdo[0], 0x2B);
  std::vector<std::uint8_t> bytes;
  ASSERT_TRUE(EncodeCoeMailbox(m, 128, bytes).ok());
  EXPECT_EQ(bytes.size(), 128u);
  EXPECT_EQ(GetU16(bytes.data()), 10);  // an expedited transfer has mailbox length 10
  auto back = DecodeCoeMailbox(bytes);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->counter, 3);
  EXPECT_EQ(back->service, coe::kSdoRequest);
  std::uint16_t index = 0;
  std::uint8_t sub = 9;
  ASSERT_TRUE(SdoIndex(back->sdo, index, sub).ok());
  EXPECT_EQ(index, obj::kControlword);
  EXPECT_EQ(sub, 0);
  auto data = SdoExpeditedData(back->sdo);
  ASSERT_TRUE(data.ok());
  EXPECT_EQ(*data, std::vector<std::uint8_t>(value.begin(), value.end()));
}

TEST(MailboxTest, CommandBytesMatchTheStandard) {
  const std::uint8_t one[1] = {8}, four[4] = {1, 2, 3, 4};
  EXPECT_EQ(SdoDownloadExpedited(1, 0, one)[0], 0x2F);
  EXPECT_EQ(SdoDownloadExpedited(1, 0, four)[0], 0x23);
  EXPECT_EQ(SdoUploadExpeditedResponse(1, 0, four)[0], 0x43);
  EXPECT_EQ(SdoUploadExpeditedResponse(1, 0, one)[0], 0x4F);
  EXPECT_EQ(SdoUploadRequest(1, 0)[0], 0x40);
  EXPECT_EQ(SdoDownloadResponse(1, 0)[0], 0x60);
  EXPECT_EQ(SdoAbortMessage(1, 0, sdo::kAbortNoObject)[0], 0x80);
  // A 3-byte last segment: n = 4 unused bytes, toggle set.
  const std::uint8_t three[3] = {1, 2, 3};
  auto seg = SdoDownloadSegment(true, true, three);
  EXPECT_EQ(seg.size(), 8u);
  EXPECT_EQ(seg[0], 0x10 | (4 << 1) | 0x01);
  EXPECT_EQ(SdoSegmentData(seg).size(), 3u);
  std::vector<std::uint8_t> long_data(40, 5);
  auto long_seg = SdoUploadSegmentResponse(false, false, long_data);
  EXPECT_EQ(SdoSegmentData(long_seg).size(), 40u);
}

TEST(MailboxTest, MalformedMailboxesAreRejected) {
  std::vector<std::uint8_t> b(16, 0);
  EXPECT_EQ(DecodeCoeMailbox(std::span(b).first(7)).status().code(),
            absl::StatusCode::kInvalidArgument);
  PutU16(b.data(), 100);  // length beyond the buffer
  b[5] = mbx::kTypeCoe;
  EXPECT_EQ(DecodeCoeMailbox(b).status().code(), absl::StatusCode::kInvalidArgument);
  PutU16(b.data(), 4);
  b[5] = 0x05;  // FoE
  EXPECT_EQ(DecodeCoeMailbox(b).status().code(), absl::StatusCode::kInvalidArgument);
  b[5] = mbx::kTypeError;
  EXPECT_EQ(DecodeCoeMailbox(b).status().code(), absl::StatusCode::kFailedPrecondition);
  CoeMailbox m;
  m.sdo.assign(200, 0);
  std::vector<std::uint8_t> out;
  EXPECT_EQ(EncodeCoeMailbox(m, 128, out).code(), absl::StatusCode::kInvalidArgument);
}

TEST(TransportTest, InMemoryLinkDeliversInOrderAndTimesOut) {
  auto [a, b] = CreateInMemoryLink(4);
  std::array<std::uint8_t, kMaxFrameBytes> buf{};
  EXPECT_EQ(b->Receive(buf, absl::Milliseconds(1)).status().code(),
            absl::StatusCode::kDeadlineExceeded);
  const std::uint8_t f1[3] = {1, 2, 3}, f2[2] = {4, 5};
  ASSERT_TRUE(a->Send(f1).ok());
  ASSERT_TRUE(a->Send(f2).ok());
  auto n = b->Receive(buf, absl::Milliseconds(10));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 3u);
  EXPECT_EQ(buf[2], 3);
  n = b->Receive(buf, absl::Milliseconds(10));
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 2u);
  // A full queue drops, like a wire whose receiver does not read.
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(a->Send(f1).ok());
  int got = 0;
  while (b->Receive(buf, absl::Milliseconds(1)).ok()) ++got;
  EXPECT_EQ(got, 4);
  // The other direction, across threads.
  std::thread t([&] { EXPECT_TRUE(b->Send(f2).ok()); });
  n = a->Receive(buf, absl::Seconds(2));
  t.join();
  ASSERT_TRUE(n.ok());
  EXPECT_EQ(*n, 2u);
  b.reset();
  EXPECT_EQ(a->Receive(buf, absl::Milliseconds(5)).status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(a->Send(f1).code(), absl::StatusCode::kUnavailable);
}

TEST(TransportTest, RawSocketNamesAMissingInterface) {
  auto t = OpenRawSocket("nosuchif0");
  ASSERT_FALSE(t.ok());
  EXPECT_EQ(t.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(t.status().message().find("nosuchif0"), std::string::npos);
  EXPECT_EQ(OpenRawSocket("").status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace inkcell::ethercat
