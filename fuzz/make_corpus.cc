// Writes the fuzzers' seed corpus with the product's own writers and encoders, so the seeds are
// the files the product really produces: fuzz_make_corpus <dir> writes <dir>/<target>/<seed>.
// The JSON seeds (recipes, cells, plans) are copies of files the product ships or writes, kept
// in the corpus directly.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "common/cloud_io.h"
#include "common/file_util.h"
#include "services/inspection/core/image_io.h"
#include "services/motion/core/trajectory.h"
#include "services/motion/ethercat/frame.h"
#include "services/motion/ethercat/mailbox.h"
#include "services/motion/ethercat/sii.h"

namespace fs = std::filesystem;
namespace ec = inkcell::ethercat;

namespace {

fs::path root;

void Write(const std::string& target, const std::string& name, const std::string& bytes) {
  fs::create_directories(root / target);
  std::ofstream(root / target / name, std::ios::binary) << bytes;
}
void Write(const std::string& target, const std::string& name,
           const std::vector<std::uint8_t>& bytes) {
  Write(target, name, std::string(bytes.begin(), bytes.end()));
}
std::string Le32(std::uint32_t v) {
  std::string s(4, '\0');
  for (int i = 0; i < 4; ++i) s[i] = static_cast<char>(v >> (8 * i));
  return s;
}

void Clouds() {
  inkcell::PointCloud c;
  for (int i = 0; i < 12; ++i) {
    const double a = 0.5 * i;
    c.points.emplace_back(110 * std::cos(a), 110 * std::sin(a), 3.0f * i - 15);
    c.colors.push_back(inkcell::Rgb{static_cast<std::uint8_t>(20 * i), 128, 200});
    c.labels.push_back(i % 3);
  }
  const fs::path tmp = fs::temp_directory_path() / "inkcell-corpus.ply";
  if (inkcell::WritePly(tmp.string(), c, {}).ok()) {
    Write("cloud_io_fuzzer", "binary_le_rgb_label.ply",
          *inkcell::ReadFileToString(tmp.string(), 1 << 20));
  }
  fs::remove(tmp);
  Write("cloud_io_fuzzer", "ascii.ply",
        "ply\nformat ascii 1.0\ncomment mm\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "110.0 0 0\n0 110.5 0\n0 0 -109.9\n3 0 1 2\n");
  Write("cloud_io_fuzzer", "binary_be.ply",
        std::string("ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty double x\n"
                    "property double y\nproperty double z\nend_header\n") +
            std::string("\x40\x5b\x80\0\0\0\0\0\0\0\0\0\0\0\0\0\xc0\x5b\x80\0\0\0\0\0", 24));
  const std::string pcd_head =
      "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\n"
      "TYPE F F F\nCOUNT 1 1 1\nWIDTH 4\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 4\nDATA ";
  Write("cloud_io_fuzzer", "ascii.pcd",
        pcd_head + "ascii\n1 2 3\n110 0 0\n0 -110 0.5\nnan nan nan\n");
  std::string floats;
  for (float v : {1.f, 2.f, 3.f, 110.f, 0.f, 0.f, 0.f, -110.f, .5f, 7.f, 8.f, 9.f}) {
    floats.append(reinterpret_cast<const char*>(&v), 4);
  }
  Write("cloud_io_fuzzer", "binary.pcd", pcd_head + "binary\n" + floats);
  // binary_compressed: compressed size, raw size, LZF block (a literal of 4 bytes, then one long
  // back-reference of 44 bytes at distance 4: four points (1, 1, 1)).
  const std::string lzf = std::string("\x03\x00\x00\x80\x3f", 5) + "\xe0\x23\x03";
  Write("cloud_io_fuzzer", "binary_compressed.pcd",
        pcd_head + "binary_compressed\n" + Le32(static_cast<std::uint32_t>(lzf.size())) + Le32(48) +
            lzf);
  Write("cloud_io_fuzzer", "points.xyz", "# x y z in mm\n110 0 0\n0,110,0\n0 0 110 255 0 0\n");
}

void Images() {
  inkcell::inspection::Photo p = inkcell::inspection::MakePhoto(16, 12, 3, 8);
  for (std::size_t i = 0; i < p.data.size(); ++i) p.data[i] = static_cast<std::uint8_t>(i * 7);
  inkcell::inspection::Photo g = inkcell::inspection::MakePhoto(9, 8, 1, 16);
  for (std::size_t i = 0; i < g.data.size(); ++i) g.data[i] = static_cast<std::uint8_t>(i * 13);
  for (const char* target : {"image_header_fuzzer", "image_decode_fuzzer"}) {
    for (const char* fmt : {"png", "jpg", "tiff"}) {
      Write(target, std::string("rgb8.") + fmt, *inkcell::inspection::EncodePhoto(p, fmt));
      if (std::string(fmt) != "jpg") {
        Write(target, std::string("grey16.") + fmt, *inkcell::inspection::EncodePhoto(g, fmt));
      }
    }
  }
}

void Frames() {
  ec::Frame f;
  ec::Datagram& brd = f.datagrams.emplace_back();
  brd.command = ec::Command::kBrd;
  brd.SetPhysical(0, 0x0000);
  brd.data.resize(2);
  Write("ethercat_frame_fuzzer", "brd.bin", *ec::EncodeFrame(f));
  ec::Datagram& lrw = f.datagrams.emplace_back();
  lrw.command = ec::Command::kLrw;
  lrw.index = 7;
  lrw.address = 0x00010000;
  lrw.data = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  lrw.wkc = 3;
  ec::Datagram& aprd = f.datagrams.emplace_back();
  aprd.command = ec::Command::kAprd;
  aprd.index = 9;
  aprd.SetPhysical(0xffff, 0x0130);
  aprd.data.resize(2);
  aprd.circulating = true;
  Write("ethercat_frame_fuzzer", "brd_lrw_aprd.bin", *ec::EncodeFrame(f));
}

void Mailboxes() {
  auto put = [](const char* name, std::uint8_t service, std::vector<std::uint8_t> sdo) {
    ec::CoeMailbox m;
    m.counter = 2;
    m.address = 0x1001;
    m.service = service;
    m.sdo = std::move(sdo);
    std::vector<std::uint8_t> out;
    if (ec::EncodeCoeMailbox(m, 48, out).ok()) Write("ethercat_mailbox_fuzzer", name, out);
  };
  const std::uint8_t u32[4] = {0x08, 0x00, 0x00, 0x00};
  const std::uint8_t bytes[10] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  put("upload_request.bin", ec::coe::kSdoRequest, ec::SdoUploadRequest(0x6041, 0));
  put("download_expedited.bin", ec::coe::kSdoRequest, ec::SdoDownloadExpedited(0x6060, 0, u32));
  put("upload_expedited_response.bin", ec::coe::kSdoResponse,
      ec::SdoUploadExpeditedResponse(0x6041, 0, std::span(u32, 2)));
  put("upload_normal_response.bin", ec::coe::kSdoResponse,
      ec::SdoUploadNormalResponse(0x1008, 0, 10, std::span(bytes, 6)));
  put("download_normal.bin", ec::coe::kSdoRequest, ec::SdoDownloadNormal(0x1c12, 0, 10, bytes));
  put("download_segment.bin", ec::coe::kSdoRequest,
      ec::SdoDownloadSegment(true, true, std::span(bytes, 3)));
  put("upload_segment_response.bin", ec::coe::kSdoResponse,
      ec::SdoUploadSegmentResponse(false, true, std::span(bytes, 4)));
  put("abort.bin", ec::coe::kSdoRequest, ec::SdoAbortMessage(0x6060, 0, ec::sdo::kAbortNoObject));
}

// A drive's SII as ETG.2010 lays it out: header, strings, General, FMMU, SyncM, RxPDO, TxPDO,
// DC, end marker (bytes little-endian).
void SiiImages() {
  std::vector<std::uint16_t> w(0x40, 0);
  w[0x08] = 0x0ACE;
  w[0x0A] = 0x2001;
  w[0x0B] = 0x0040;
  w[0x0C] = 1;
  w[0x18] = 0x1000;
  w[0x19] = 128;
  w[0x1A] = 0x1080;
  w[0x1B] = 128;
  w[0x1C] = ec::sii::kProtocolCoe;
  w[0x3E] = 1;
  auto cat = [&](std::uint16_t type, std::vector<std::uint8_t> b) {
    if (b.size() % 2) b.push_back(0);
    w.push_back(type);
    w.push_back(static_cast<std::uint16_t>(b.size() / 2));
    for (std::size_t i = 0; i < b.size(); i += 2) {
      w.push_back(static_cast<std::uint16_t>(b[i] | (b[i + 1] << 8)));
    }
  };
  cat(ec::sii_cat::kStrings, {2, 5, 'd', 'r', 'i', 'v', 'e', 3, 'D', 'C', '0'});
  std::vector<std::uint8_t> general(32, 0);
  general[3] = 1;
  general[5] = 0x0F;
  cat(ec::sii_cat::kGeneral, general);
  cat(ec::sii_cat::kFmmu, {1, 2, 3, 0xFF});
  cat(ec::sii_cat::kSyncM, {0x00, 0x10, 128, 0, 0x26, 0, 1, 1, 0x80, 0x10, 128, 0, 0x22, 0, 1, 2,
                            0x00, 0x11, 6,   0, 0x64, 0, 1, 3, 0x80, 0x11, 10,  0, 0x20, 0, 1, 4});
  cat(ec::sii_cat::kRxPdo,
      {0x00, 0x16, 2, 2, 0, 0, 3, 0, 0x40, 0x60, 0, 0, 6, 16, 0, 0, 0x7A, 0x60, 0, 0, 4, 32, 0, 0});
  cat(ec::sii_cat::kTxPdo, {0x00, 0x1A, 1, 3, 0, 0, 3, 0, 0x41, 0x60, 0, 0, 6, 16, 0, 0});
  std::vector<std::uint8_t> dc(24, 0);
  dc[15] = 0x03;
  dc[16] = 1;
  dc[18] = 2;
  cat(ec::sii_cat::kDc, dc);
  w.push_back(ec::sii_cat::kEnd);
  std::vector<std::uint8_t> bytes;
  for (std::uint16_t v : w) {
    bytes.push_back(static_cast<std::uint8_t>(v));
    bytes.push_back(static_cast<std::uint8_t>(v >> 8));
  }
  Write("sii_fuzzer", "drive.bin", bytes);
}

void Trajectories() {
  inkcell::motion::Trajectory t;
  t.cycle_s = 0.001;
  for (int k = 0; k < 6; ++k) {
    inkcell::motion::TrajectorySample s;
    s.t = k * t.cycle_s;
    for (int j = 0; j < 7; ++j) s.q[j] = 0.1 * j + 0.001 * k;
    s.valve = k >= 2 && k < 5;
    t.samples.push_back(s);
  }
  const fs::path tmp = fs::temp_directory_path() / "inkcell-corpus-traj.csv";
  if (inkcell::motion::WriteTrajectoryCsv(tmp.string(), t).ok()) {
    Write("trajectory_fuzzer", "six_rows.csv", *inkcell::ReadFileToString(tmp.string(), 1 << 20));
  }
  fs::remove(tmp);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_make_corpus <corpus dir>\n");
    return 2;
  }
  root = argv[1];
  Clouds();
  Images();
  Frames();
  Mailboxes();
  SiiImages();
  Trajectories();
  return 0;
}
