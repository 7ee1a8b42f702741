// The scan service's store without gRPC: uploads (chunks, checksum, size, conflicts), processing
// into DIR/scans/<id> and reading a result back, with the status codes of scan_store.h and no
// half-written file left behind.
#include "services/scan/server/scan_store.h"

#include <stdlib.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/cloud_io.h"
#include "common/file_util.h"
#include "common/sha256.h"
#include "common/tmpfs_test_util.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "sim/scan/scan_simulator.h"

namespace inkcell::scan_server {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

std::string MakeTempDir() {
  std::string templ = absl::StrCat(::testing::TempDir(), "/scan_store_test-XXXXXX");
  EXPECT_NE(::mkdtemp(templ.data()), nullptr);
  return templ;
}

// Every entry of `dir` whose name starts with ".tmp-" (an unfinished upload or result).
std::vector<std::string> Leftovers(const std::string& dir) {
  std::vector<std::string> out;
  for (const fs::directory_entry& e : fs::directory_iterator(dir)) {
    if (absl::StartsWith(e.path().filename().string(), ".tmp-")) out.push_back(e.path());
  }
  return out;
}

std::string XyzBytes(const PointCloud& cloud) {
  std::string bytes(cloud.size() * 12, '\0');
  std::memcpy(bytes.data(), cloud.points.data(), bytes.size());
  return bytes;
}

UploadInfo HeaderFor(const std::string& scan_id, const std::string& bytes) {
  UploadInfo u;
  u.scan_id = scan_id;
  u.ball_id = "ball-" + scan_id;
  u.point_count = bytes.size() / 12;
  u.total_bytes = bytes.size();
  u.layout = UploadLayout::kXyzF32Le;
  u.units = scan::Units::kMillimetres;
  u.sha256_hex = Sha256Hex(bytes);
  return u;
}

// Begin, Append in `chunk`-byte pieces, Commit.
absl::StatusOr<UploadInfo> Upload(const ScanStoreOptions& o, const UploadInfo& header,
                                  const std::string& bytes, std::size_t chunk) {
  absl::StatusOr<std::unique_ptr<UploadWriter>> w = UploadWriter::Begin(o, header);
  if (!w.ok()) return w.status();
  for (std::size_t i = 0; i < bytes.size(); i += chunk) {
    if (absl::Status s = (*w)->Append(absl::string_view(bytes).substr(i, chunk)); !s.ok()) return s;
  }
  return (*w)->Commit();
}

ProcessRequest ById(const std::string& scan_id, const std::string& recipe = "") {
  ProcessRequest r;
  r.scan_id = scan_id;
  r.recipe = recipe;
  return r;
}

const sim::SimulatedScan& Ball() {
  static const sim::SimulatedScan* scan = [] {
    sim::ScanSimOptions o;
    o.seed = 11;
    o.points = 100'000;
    absl::StatusOr<sim::SimulatedScan> s = sim::SimulateScan(o);
    EXPECT_TRUE(s.ok()) << s.status();
    return new sim::SimulatedScan(*std::move(s));
  }();
  return *scan;
}

class ScanStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    options_.data_dir = MakeTempDir();
    ASSERT_TRUE(PrepareDataDir(options_).ok());
  }
  void TearDown() override { fs::remove_all(options_.data_dir); }
  std::string Uploads() const { return options_.data_dir + "/uploads"; }
  std::string Scans() const { return options_.data_dir + "/scans"; }

  ScanStoreOptions options_;
};

TEST_F(ScanStoreTest, UploadInChunksIsStoredWholeAndFoundAgain) {
  std::string bytes;
  for (int i = 0; i < 3000; ++i) bytes.append(reinterpret_cast<const char*>(&i), sizeof i);
  const UploadInfo header = HeaderFor("scan-1", bytes);
  const absl::StatusOr<UploadInfo> done = Upload(options_, header, bytes, 1000);
  ASSERT_TRUE(done.ok()) << done.status();
  EXPECT_EQ(done->sha256_hex, header.sha256_hex);

  const absl::StatusOr<UploadInfo> found = FindUpload(options_, "scan-1");
  ASSERT_TRUE(found.ok()) << found.status();
  EXPECT_EQ(found->scan_id, "scan-1");
  EXPECT_EQ(found->ball_id, "ball-scan-1");
  EXPECT_EQ(found->point_count, 1000u);
  EXPECT_EQ(found->total_bytes, bytes.size());
  EXPECT_EQ(found->units, scan::Units::kMillimetres);
  EXPECT_EQ(found->sha256_hex, header.sha256_hex);
  // The bytes are stored as sent: exactly one .bin beside its record, no temporary file.
  int bins = 0;
  for (const fs::directory_entry& e : fs::directory_iterator(Uploads())) {
    if (e.path().extension() != ".bin") continue;
    ++bins;
    const absl::StatusOr<std::string> stored = ReadFileToString(e.path());
    ASSERT_TRUE(stored.ok());
    EXPECT_EQ(*stored, bytes);
  }
  EXPECT_EQ(bins, 1);
  EXPECT_THAT(Leftovers(Uploads()), ::testing::IsEmpty());

  // The same content again is fine; other content under the same id is ALREADY_EXISTS.
  EXPECT_TRUE(Upload(options_, header, bytes, 4096).ok());
  std::string other = bytes;
  other[5] ^= 1;
  const absl::StatusOr<UploadInfo> conflict =
      Upload(options_, HeaderFor("scan-1", other), other, 1000);
  EXPECT_EQ(conflict.status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_THAT(conflict.status().message(), HasSubstr("header.scan_id"));
}

TEST_F(ScanStoreTest, BadUploadsAreRefusedAndLeaveNothing) {
  const std::string bytes(1200, '\x01');
  // Checksum mismatch: refused at Commit, nothing stored.
  UploadInfo wrong_sha = HeaderFor("bad-sha", bytes);
  wrong_sha.sha256_hex = Sha256Hex("something else");
  absl::StatusOr<UploadInfo> r = Upload(options_, wrong_sha, bytes, 100);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("header.sha256_hex: checksum mismatch"));
  EXPECT_EQ(FindUpload(options_, "bad-sha").status().code(), absl::StatusCode::kNotFound);

  // The stream ends early.
  {
    absl::StatusOr<std::unique_ptr<UploadWriter>> w =
        UploadWriter::Begin(options_, HeaderFor("short", bytes));
    ASSERT_TRUE(w.ok());
    ASSERT_TRUE((*w)->Append(absl::string_view(bytes).substr(0, 600)).ok());
    const absl::StatusOr<UploadInfo> c = (*w)->Commit();
    EXPECT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(c.status().message(), HasSubstr("header.total_bytes"));
  }
  // More bytes than declared.
  {
    absl::StatusOr<std::unique_ptr<UploadWriter>> w =
        UploadWriter::Begin(options_, HeaderFor("long", bytes));
    ASSERT_TRUE(w.ok());
    ASSERT_TRUE((*w)->Append(bytes).ok());
    const absl::Status s = (*w)->Append("x");
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(s.message(), HasSubstr("header.total_bytes"));
  }
  // A client that goes away half-way: its temporary file exists while it streams, then goes.
  {
    absl::StatusOr<std::unique_ptr<UploadWriter>> w =
        UploadWriter::Begin(options_, HeaderFor("abandoned", bytes));
    ASSERT_TRUE(w.ok());
    ASSERT_TRUE((*w)->Append(absl::string_view(bytes).substr(0, 120)).ok());
    EXPECT_EQ(Leftovers(Uploads()).size(), 1u);
  }
  EXPECT_EQ(FindUpload(options_, "abandoned").status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(fs::is_empty(Uploads())) << "no record, no .bin, no temporary file";

  // Header checks before anything is stored.
  UploadInfo h = HeaderFor("sizes", bytes);
  h.total_bytes = 1000;
  EXPECT_EQ(UploadWriter::Begin(options_, h).status().code(), absl::StatusCode::kInvalidArgument);
  h = HeaderFor("", bytes);
  EXPECT_EQ(UploadWriter::Begin(options_, h).status().code(), absl::StatusCode::kInvalidArgument);
  h = HeaderFor("many", bytes);
  h.point_count = options_.max_points + 1;
  h.total_bytes = h.point_count * 12;
  EXPECT_EQ(UploadWriter::Begin(options_, h).status().code(), absl::StatusCode::kResourceExhausted);
  h = HeaderFor("hex", bytes);
  h.sha256_hex = std::string(64, 'A');
  EXPECT_EQ(UploadWriter::Begin(options_, h).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(fs::is_empty(Uploads()));
}

TEST_F(ScanStoreTest, CorruptUploadRecordIsDataLoss) {
  const std::string bytes(120, '\x02');
  ASSERT_TRUE(Upload(options_, HeaderFor("rec", bytes), bytes, 60).ok());
  for (const fs::directory_entry& e : fs::directory_iterator(Uploads())) {
    if (e.path().extension() == ".json") std::ofstream(e.path()) << "{\"scan_id\": ";
  }
  EXPECT_EQ(FindUpload(options_, "rec").status().code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(FindUpload(options_, "never").status().code(), absl::StatusCode::kNotFound);
}

TEST_F(ScanStoreTest, ProcessedScanReadsBackAndRepeatsReuseIt) {
  const sim::SimulatedScan& ball = Ball();
  const std::string bytes = XyzBytes(ball.cloud);
  ASSERT_TRUE(Upload(options_, HeaderFor("ball", bytes), bytes, 1 << 20).ok());
  const absl::StatusOr<ProcessOutcome> first = ProcessScan(options_, ById("ball"));
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_FALSE(first->reused);
  EXPECT_TRUE(IsScanResultId(first->scan_result_id)) << first->scan_result_id;
  EXPECT_EQ(first->dir, Scans() + "/" + first->scan_result_id);
  EXPECT_EQ(first->scan["scan_result_id"], first->scan_result_id);
  EXPECT_EQ(first->scan["recipe"], "size5");
  EXPECT_EQ(first->scan["input"]["scan_id"], "ball");
  EXPECT_EQ(first->scan["input"]["sha256"], Sha256Hex(bytes));
  // Only the finished directory, with its three files; no temporary directory.
  EXPECT_THAT(Leftovers(Scans()), ::testing::IsEmpty());
  for (const char* f : {"scan.json", "groove_B.ply", "cleaned_B.ply"}) {
    EXPECT_TRUE(fs::is_regular_file(first->dir + "/" + f)) << f;
  }

  const absl::StatusOr<StoredScan> stored =
      LoadStoredScan(options_.data_dir, first->scan_result_id);
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_EQ(stored->recipe, "size5");
  EXPECT_EQ(stored->scan, first->scan);
  EXPECT_NEAR((stored->result.sphere.center - ball.truth.center_mm).norm(), 0.0, 0.5);
  EXPECT_NEAR(stored->result.sphere.radius_mm, ball.truth.radius_mm, 0.5);
  EXPECT_EQ(stored->result.groove_B.size(), first->scan["groove_B_points"].get<std::size_t>());
  EXPECT_GT(stored->result.groove_B.size(), 1000u);
  EXPECT_GT(stored->result.cleaned_B.size(), stored->result.groove_B.size());
  EXPECT_LT((stored->result.T_S_B.translation() - stored->result.sphere.center).norm(), 1e-6);

  // The same scan and recipe: the stored result, nothing computed. Another recipe: another id.
  const absl::StatusOr<ProcessOutcome> again = ProcessScan(options_, ById("ball"));
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_TRUE(again->reused);
  EXPECT_EQ(again->compute_ms, 0.0);
  EXPECT_EQ(again->scan_result_id, first->scan_result_id);
  EXPECT_EQ(again->scan, first->scan);
  const absl::StatusOr<ProcessOutcome> other = ProcessScan(options_, ById("ball", "size7"));
  if (other.ok()) {
    EXPECT_NE(other->scan_result_id, first->scan_result_id);
  }
}

TEST_F(ScanStoreTest, ProcessRequestErrorsHaveTheirCodes) {
  EXPECT_EQ(ProcessScan(options_, {}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ProcessScan(options_,
                        [] {
                          ProcessRequest both = ById("a");
                          both.file_path = "b";
                          return both;
                        }())
                .status()
                .code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ProcessScan(options_, ById("missing")).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(ProcessScan(options_, ById("x", "size9")).status().code(),
            absl::StatusCode::kInvalidArgument);
  ProcessRequest file;
  file.file_path = "nowhere.ply";
  file.units = scan::Units::kMillimetres;
  EXPECT_EQ(ProcessScan(options_, file).status().code(), absl::StatusCode::kNotFound);
  file.file_path = "../outside.ply";
  EXPECT_EQ(ProcessScan(options_, file).status().code(), absl::StatusCode::kInvalidArgument);
  file.units.reset();
  EXPECT_EQ(ProcessScan(options_, file).status().code(), absl::StatusCode::kInvalidArgument);

  // A file that is not a cloud: INVALID_ARGUMENT naming file_path, and no result directory.
  std::ofstream(options_.EffectiveFileRoot() + "/junk.ply") << "ply\nformat nonsense\n";
  file.file_path = "junk.ply";
  file.units = scan::Units::kMillimetres;
  const absl::Status junk = ProcessScan(options_, file).status();
  EXPECT_EQ(junk.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(junk.message(), HasSubstr("file_path"));
  EXPECT_TRUE(fs::is_empty(Scans()));
}

TEST_F(ScanStoreTest, LoadStoredScanCodes) {
  EXPECT_EQ(LoadStoredScan(options_.data_dir, "sr-../../etc").status().code(),
            absl::StatusCode::kInvalidArgument);
  const std::string id = "sr-" + std::string(32, 'a');
  EXPECT_EQ(LoadStoredScan(options_.data_dir, id).status().code(), absl::StatusCode::kNotFound);
  // A result being built (temporary directory) is not a result.
  fs::create_directories(Scans() + "/.tmp-" + id + "-1");
  std::ofstream(Scans() + "/.tmp-" + id + "-1/scan.json") << "{}";
  EXPECT_EQ(LoadStoredScan(options_.data_dir, id).status().code(), absl::StatusCode::kNotFound);

  // A stored result whose files were damaged: DATA_LOSS.
  const sim::SimulatedScan& ball = Ball();
  const std::string bytes = XyzBytes(ball.cloud);
  ASSERT_TRUE(Upload(options_, HeaderFor("ball", bytes), bytes, 1 << 20).ok());
  const absl::StatusOr<ProcessOutcome> done = ProcessScan(options_, ById("ball"));
  ASSERT_TRUE(done.ok()) << done.status();
  const std::string ply = done->dir + "/groove_B.ply";
  const absl::StatusOr<std::string> ply_bytes = ReadFileToString(ply);
  ASSERT_TRUE(ply_bytes.ok());
  std::ofstream(ply, std::ios::binary | std::ios::trunc)
      << ply_bytes->substr(0, ply_bytes->size() / 2);
  const absl::Status truncated = LoadStoredScan(options_.data_dir, done->scan_result_id).status();
  EXPECT_EQ(truncated.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(truncated.message(), HasSubstr("groove_B.ply"));
  std::ofstream(done->dir + "/scan.json", std::ios::trunc) << "[1, 2";
  EXPECT_EQ(LoadStoredScan(options_.data_dir, done->scan_result_id).status().code(),
            absl::StatusCode::kDataLoss);
  std::ofstream(done->dir + "/scan.json", std::ios::trunc) << "{\"recipe\": \"size5\"}";
  EXPECT_EQ(LoadStoredScan(options_.data_dir, done->scan_result_id).status().code(),
            absl::StatusCode::kDataLoss);
}

// On a full disk an upload and a scan result fail with RESOURCE_EXHAUSTED naming the directory,
// leave no temporary file, and the store stays as it was: the upload is not found, an earlier
// result still loads; with the space back the same requests succeed.
TEST(ScanStoreDiskTest, AFullDiskRefusesUploadsAndResultsAndLeavesTheStoreConsistent) {
  test::SmallTmpfs tmp(24 << 20);
  if (!tmp.mounted()) GTEST_SKIP() << tmp.why_not();
  ScanStoreOptions o;
  o.data_dir = tmp.path() + "/data";
  ASSERT_TRUE(PrepareDataDir(o).ok());
  const sim::SimulatedScan& ball = Ball();
  const std::string bytes = XyzBytes(ball.cloud);  // 1.2 MB
  ASSERT_TRUE(Upload(o, HeaderFor("before", bytes), bytes, 1 << 16).ok());

  tmp.Fill(256 << 10);
  const absl::StatusOr<UploadInfo> up = Upload(o, HeaderFor("full", bytes), bytes, 1 << 16);
  EXPECT_EQ(up.status().code(), absl::StatusCode::kResourceExhausted) << up.status();
  EXPECT_THAT(up.status().message(), HasSubstr(o.data_dir + "/uploads"));
  EXPECT_THAT(Leftovers(o.data_dir + "/uploads"), ::testing::IsEmpty());
  EXPECT_EQ(FindUpload(o, "full").status().code(), absl::StatusCode::kNotFound);

  const absl::StatusOr<ProcessOutcome> r = ProcessScan(o, ById("before"));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kResourceExhausted) << r.status();
  EXPECT_THAT(r.status().message(), HasSubstr(o.data_dir + "/scans"));
  EXPECT_THAT(Leftovers(o.data_dir + "/scans"), ::testing::IsEmpty());
  EXPECT_TRUE(fs::is_empty(o.data_dir + "/scans"));

  tmp.Unfill();
  ASSERT_TRUE(Upload(o, HeaderFor("full", bytes), bytes, 1 << 16).ok());
  const absl::StatusOr<ProcessOutcome> again = ProcessScan(o, ById("before"));
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_TRUE(LoadStoredScan(o.data_dir, again->scan_result_id).ok());
}

TEST(ScanStoreOptionsTest, ValidateNamesTheFlag) {
  ScanStoreOptions o;
  EXPECT_THAT(o.Validate().message(), HasSubstr("--data-dir"));
  o.data_dir = "/tmp/x";
  o.max_points = 10;
  EXPECT_THAT(o.Validate().message(), HasSubstr("--max-points"));
  o.max_points = 1'000'000;
  EXPECT_TRUE(o.Validate().ok());
  EXPECT_EQ(o.EffectiveFileRoot(), "/tmp/x/files");
}

}  // namespace
}  // namespace inkcell::scan_server
