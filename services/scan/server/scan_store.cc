#include "services/scan/server/scan_store.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <mutex>

#include "absl/strings/str_cat.h"
#include "common/atomic_dir.h"
#include "common/client_text.h"
#include "common/cloud_io.h"
#include "common/file_root.h"
#include "common/file_util.h"
#include "common/json_util.h"
#include "common/retention.h"
#include "common/status_macros.h"
#include "common/stopwatch.h"
#include "services/scan/core/scan_artifact.h"

namespace inkcell::scan_server {
namespace {

namespace fs = std::filesystem;

static_assert(std::endian::native == std::endian::little, "XYZ_F32_LE is read by memcpy");

// Bump when the scan stage's output for the same input changes, so old results are not reused.
constexpr char kScanVersion[] = "inkcell-scan-v1";

std::mutex& CommitMutex() {
  static std::mutex mu;
  return mu;
}

std::string UploadKey(absl::string_view scan_id) { return Sha256Hex(scan_id).substr(0, 32); }

std::string UploadsDir(const ScanStoreOptions& o) { return o.data_dir + "/uploads"; }
std::string ScansDir(const std::string& data_dir) { return data_dir + "/scans"; }

std::string UniqueSuffix() {
  static std::atomic<unsigned> counter{0};
  return absl::StrCat(::getpid(), "-", counter.fetch_add(1));
}

// ENOSPC/EDQUOT → RESOURCE_EXHAUSTED, EACCES → PERMISSION_DENIED, ... (file_util.h).
absl::Status ErrnoError(absl::string_view what) { return inkcell::ErrnoToStatus(errno, what); }

nlohmann::json UploadToJson(const UploadInfo& u) {
  return {{"scan_id", u.scan_id},
          {"ball_id", u.ball_id},
          {"point_count", u.point_count},
          {"total_bytes", u.total_bytes},
          {"layout", UploadLayoutName(u.layout)},
          {"units", scan::UnitsName(u.units)},
          {"sha256", u.sha256_hex}};
}

absl::StatusOr<UploadInfo> UploadFromJson(const nlohmann::json& j) {
  try {
    UploadInfo u;
    u.scan_id = j.at("scan_id").get<std::string>();
    u.ball_id = j.at("ball_id").get<std::string>();
    u.point_count = j.at("point_count").get<std::uint64_t>();
    u.total_bytes = j.at("total_bytes").get<std::uint64_t>();
    u.layout =
        j.at("layout").get<std::string>() == "file" ? UploadLayout::kFile : UploadLayout::kXyzF32Le;
    INKCELL_ASSIGN_OR_RETURN(u.units, scan::ParseUnits(j.at("units").get<std::string>()));
    u.sha256_hex = j.at("sha256").get<std::string>();
    return u;
  } catch (const nlohmann::json::exception& e) {
    return absl::DataLossError(absl::StrCat("upload record: ", e.what()));
  }
}

absl::StatusOr<PointCloud> DecodeXyzF32(absl::string_view bytes) {
  if (bytes.size() % 12 != 0) {
    return absl::DataLossError(
        absl::StrCat("stored upload is ", bytes.size(), " bytes, not a multiple of 12"));
  }
  PointCloud cloud;
  cloud.points.resize(bytes.size() / 12);
  std::memcpy(static_cast<void*>(cloud.points.data()), bytes.data(), bytes.size());
  return cloud;
}

// Builds DIR/scans/<id> from a finished scan stage through a temporary directory (atomic_dir.h).
absl::Status WriteResult(const std::string& data_dir, const std::string& id,
                         const scan::ScanResult& r, const nlohmann::json& scan_json) {
  const std::string final_dir = absl::StrCat(ScansDir(data_dir), "/", id);
  INKCELL_ASSIGN_OR_RETURN(
      Published published,
      PublishDirectory(ScansDir(data_dir), id, [&](const std::string& tmp) -> absl::Status {
        PointCloud groove, cleaned;
        groove.points = r.groove_B;
        cleaned.points = r.cleaned_B;
        INKCELL_RETURN_IF_ERROR(WritePly(tmp + "/groove_B.ply", groove, {}));
        INKCELL_RETURN_IF_ERROR(WritePly(tmp + "/cleaned_B.ply", cleaned, {}));
        return WriteFileAtomic(tmp + "/scan.json", scan_json.dump(2) + "\n");
      }));
  // Another request for the same id finished first: its result is the same one.
  if (published == Published::kExisting && !fs::exists(final_dir + "/scan.json")) {
    return absl::InternalError(
        absl::StrCat("cannot rename into ", final_dir, ": it exists without scan.json"));
  }
  return absl::OkStatus();
}

absl::StatusOr<nlohmann::json> ReadJsonFile(const std::string& path) {
  INKCELL_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path, std::size_t{64} << 20));
  nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object()) {
    return absl::DataLossError(absl::StrCat(path, " is not a JSON object"));
  }
  return j;
}

// A stored scan.json, checked against the contract: a stored file that is not one is DATA_LOSS.
absl::StatusOr<nlohmann::json> ReadStoredScanJson(const std::string& dir) {
  const std::string path = dir + "/scan.json";
  INKCELL_ASSIGN_OR_RETURN(nlohmann::json j, ReadJsonFile(path));
  if (absl::Status s = scan::ScanArtifactFromJson(j).status(); !s.ok()) {
    return absl::DataLossError(absl::StrCat(path, ": ", s.message()));
  }
  return j;
}

}  // namespace

absl::Status ScanStoreOptions::Validate() const {
  if (data_dir.empty()) return absl::InvalidArgumentError("--data-dir: required");
  if (max_points < 1000 || max_points > 500'000'000) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max-points: ", max_points, "; must be 1000..500000000"));
  }
  if (max_file_bytes < 1024) {
    return absl::InvalidArgumentError(absl::StrCat("--max-file-bytes: ", max_file_bytes));
  }
  return absl::OkStatus();
}

std::string ScanStoreOptions::EffectiveFileRoot() const {
  return file_root.empty() ? data_dir + "/files" : file_root;
}

absl::Status PrepareDataDir(const ScanStoreOptions& options) {
  INKCELL_RETURN_IF_ERROR(options.Validate());
  std::error_code ec;
  std::vector<std::string> dirs = {UploadsDir(options), ScansDir(options.data_dir)};
  if (options.file_root.empty()) dirs.push_back(options.EffectiveFileRoot());
  for (const std::string& d : dirs) {
    fs::create_directories(d, ec);
    if (ec)
      return absl::InternalError(absl::StrCat("--data-dir: cannot create ", d, ": ", ec.message()));
  }
  // A configured root must exist: a typo would otherwise refuse every file_path at run time.
  absl::StatusOr<FileRoot> root = FileRoot::Open(options.EffectiveFileRoot());
  if (!root.ok()) {
    return absl::Status(root.status().code(),
                        absl::StrCat("--file-root: ", root.status().message()));
  }
  return absl::OkStatus();
}

const char* UploadLayoutName(UploadLayout layout) {
  return layout == UploadLayout::kFile ? "file" : "xyz_f32_le";
}

// ---------------------------------------------------------------------------------------------
// Uploads

UploadWriter::UploadWriter(const ScanStoreOptions& options, UploadInfo info)
    : options_(options), info_(std::move(info)) {}

absl::StatusOr<std::unique_ptr<UploadWriter>> UploadWriter::Begin(const ScanStoreOptions& options,
                                                                  UploadInfo info) {
  if (info.scan_id.empty() || info.scan_id.size() > 128) {
    return absl::InvalidArgumentError(absl::StrCat("header.scan_id: ", info.scan_id.size(),
                                                   " characters; must be 1–128 printable ASCII"));
  }
  for (char c : info.scan_id) {
    if (c < 0x20 || c > 0x7e) {
      return absl::InvalidArgumentError("header.scan_id: must be printable ASCII (0x20–0x7e)");
    }
  }
  if (!IsSha256Hex(info.sha256_hex)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "header.sha256_hex: '", info.sha256_hex.substr(0, 80),
        "' is not 64 lower-case hex characters (SHA-256 of all chunk bytes in order)"));
  }
  if (info.point_count > options.max_points) {
    return absl::ResourceExhaustedError(absl::StrCat("header.point_count: ", info.point_count,
                                                     " points exceed this server's limit of ",
                                                     options.max_points, " (--max-points)"));
  }
  if (info.layout == UploadLayout::kXyzF32Le) {
    if (info.point_count == 0) {
      return absl::InvalidArgumentError("header.point_count: 0; a scan needs points");
    }
    if (info.total_bytes != info.point_count * 12) {
      return absl::InvalidArgumentError(absl::StrCat(
          "header.total_bytes: ", info.total_bytes, " but header.point_count ", info.point_count,
          " × 12 bytes (CLOUD_LAYOUT_XYZ_F32_LE) = ", info.point_count * 12));
    }
  } else {
    if (info.total_bytes == 0) {
      return absl::InvalidArgumentError("header.total_bytes: 0; a file upload needs bytes");
    }
    if (info.total_bytes > options.max_file_bytes) {
      return absl::ResourceExhaustedError(absl::StrCat("header.total_bytes: ", info.total_bytes,
                                                       " bytes exceed this server's file limit of ",
                                                       options.max_file_bytes));
    }
  }
  if (absl::StatusOr<UploadInfo> old = FindUpload(options, info.scan_id);
      old.ok() && old->sha256_hex != info.sha256_hex) {
    return absl::AlreadyExistsError(
        absl::StrCat("header.scan_id: '", ClientText(info.scan_id),
                     "' was already uploaded with other content (sha256 ", old->sha256_hex,
                     "); choose a new scan_id"));
  }
  std::unique_ptr<UploadWriter> w(new UploadWriter(options, std::move(info)));
  w->tmp_path_ =
      absl::StrCat(UploadsDir(options), "/.tmp-", UploadKey(w->info_.scan_id), "-", UniqueSuffix());
  w->file_ = std::fopen(w->tmp_path_.c_str(), "wb");
  if (w->file_ == nullptr) return ErrnoError(absl::StrCat("cannot create ", w->tmp_path_));
  return w;
}

UploadWriter::~UploadWriter() {
  if (file_ != nullptr) std::fclose(file_);
  if (!committed_ && !tmp_path_.empty()) std::remove(tmp_path_.c_str());
}

absl::Status UploadWriter::Append(absl::string_view chunk) {
  if (committed_ || file_ == nullptr) return absl::FailedPreconditionError("upload finished");
  if (received_ + chunk.size() > info_.total_bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("chunk: the upload passes header.total_bytes = ", info_.total_bytes, " (",
                     received_ + chunk.size(), " bytes received so far)"));
  }
  sha_.Update(chunk);
  if (std::fwrite(chunk.data(), 1, chunk.size(), file_) != chunk.size()) {
    return ErrnoError(absl::StrCat(UploadsDir(options_), ": cannot store the upload"));
  }
  received_ += chunk.size();
  return absl::OkStatus();
}

absl::StatusOr<UploadInfo> UploadWriter::Commit() {
  if (committed_ || file_ == nullptr) return absl::FailedPreconditionError("upload finished");
  if (received_ != info_.total_bytes) {
    return absl::InvalidArgumentError(absl::StrCat("header.total_bytes: ", info_.total_bytes,
                                                   " declared but the stream ended after ",
                                                   received_, " bytes"));
  }
  const std::string got = sha_.HexDigest();
  if (got != info_.sha256_hex) {
    return absl::InvalidArgumentError(
        absl::StrCat("header.sha256_hex: checksum mismatch: declared ", info_.sha256_hex,
                     ", received bytes hash to ", got));
  }
  const bool flushed = std::fflush(file_) == 0 && ::fsync(::fileno(file_)) == 0;
  const int flush_errno = errno;  // fclose may overwrite it
  const bool closed = std::fclose(file_) == 0;
  file_ = nullptr;
  if (!flushed || !closed) {
    if (!flushed) errno = flush_errno;
    return ErrnoError(absl::StrCat(UploadsDir(options_), ": cannot store the upload"));
  }

  std::lock_guard<std::mutex> lock(CommitMutex());
  if (absl::StatusOr<UploadInfo> old = FindUpload(options_, info_.scan_id); old.ok()) {
    if (old->sha256_hex != info_.sha256_hex) {
      return absl::AlreadyExistsError(absl::StrCat("header.scan_id: '", ClientText(info_.scan_id),
                                                   "' was uploaded meanwhile with other content"));
    }
    return *old;  // same bytes already stored; the temporary file goes in the destructor
  }
  const std::string base = absl::StrCat(UploadsDir(options_), "/", UploadKey(info_.scan_id));
  if (std::rename(tmp_path_.c_str(), (base + ".bin").c_str()) != 0) {
    return ErrnoError(absl::StrCat("cannot move the upload to ", base, ".bin"));
  }
  committed_ = true;
  // The record is written last: its presence means the bytes are whole.
  INKCELL_RETURN_IF_ERROR(WriteFileAtomic(base + ".json", UploadToJson(info_).dump() + "\n"));
  return info_;
}

absl::StatusOr<UploadInfo> FindUpload(const ScanStoreOptions& options, absl::string_view scan_id) {
  const std::string path = absl::StrCat(UploadsDir(options), "/", UploadKey(scan_id), ".json");
  if (!fs::exists(path)) {
    return absl::NotFoundError(absl::StrCat("scan_id: '", ClientText(scan_id),
                                            "' has not been uploaded (UploadScan it first)"));
  }
  INKCELL_ASSIGN_OR_RETURN(nlohmann::json j, ReadJsonFile(path));
  INKCELL_ASSIGN_OR_RETURN(UploadInfo u, UploadFromJson(j));
  if (u.scan_id != scan_id) return absl::DataLossError("upload record key collision");
  return u;
}

// ---------------------------------------------------------------------------------------------
// Processing

bool IsScanResultId(absl::string_view id) {
  return id.size() == 35 && id.substr(0, 3) == "sr-" &&
         IsSha256Hex(absl::StrCat(id.substr(3), std::string(32, '0')));
}

absl::StatusOr<ProcessOutcome> ProcessScan(const ScanStoreOptions& options,
                                           const ProcessRequest& req) {
  if (req.scan_id.empty() == req.file_path.empty()) {
    return absl::InvalidArgumentError("source: set exactly one of scan_id or file_path");
  }
  const std::string recipe_name = req.recipe.empty() ? "size5" : req.recipe;
  absl::StatusOr<Recipe> recipe = BuiltinRecipe(recipe_name);
  if (!recipe.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("recipe: '", ClientText(recipe_name),
                     "' is not a recipe of this server; say size5, size6 or size7"));
  }
  if (!req.scan_id.empty()) {
    // The upload header's rule (1–128 printable ASCII): anything else was never uploaded.
    const bool printable = std::all_of(req.scan_id.begin(), req.scan_id.end(),
                                       [](char c) { return c >= 0x20 && c <= 0x7e; });
    if (req.scan_id.size() > 128 || !printable) {
      return absl::InvalidArgumentError(
          absl::StrCat("scan_id: '", ClientText(req.scan_id),
                       "' is not a scan id (1–128 printable ASCII characters)"));
    }
  }

  // The input: its SHA-256 and how to read it (read lazily: a repeat needs only the hash).
  nlohmann::json input;
  std::string input_sha, layout;
  scan::Units units = scan::Units::kAuto;
  std::string bytes;  // file_path sources are read once, for both the hash and the parse
  std::optional<UploadInfo> upload;
  if (!req.scan_id.empty()) {
    INKCELL_ASSIGN_OR_RETURN(UploadInfo u, FindUpload(options, req.scan_id));
    if (req.units && *req.units != u.units) {
      return absl::InvalidArgumentError(
          absl::StrCat("units: '", scan::UnitsName(*req.units), "' but the upload's header says '",
                       scan::UnitsName(u.units), "'; leave units unset for uploads"));
    }
    units = u.units;
    input_sha = u.sha256_hex;
    layout = UploadLayoutName(u.layout);
    input = {{"source", "upload"}, {"scan_id", u.scan_id}, {"upload_ball_id", u.ball_id}};
    upload = std::move(u);
  } else {
    if (!req.units) {
      return absl::InvalidArgumentError(
          "units: UNITS_UNSPECIFIED; say UNITS_MILLIMETRES, UNITS_METRES or UNITS_AUTO");
    }
    units = *req.units;
    // Opened once, beneath the root, and read from that descriptor (no check-then-open race).
    absl::StatusOr<FileRoot> root = FileRoot::Open(options.EffectiveFileRoot());
    if (!root.ok())
      return absl::InternalError(absl::StrCat("file root: ", root.status().message()));
    absl::StatusOr<std::string> rel = root->Relative("file_path", req.file_path);
    if (!rel.ok()) return rel.status();
    absl::StatusOr<std::string> content =
        root->ReadFile("file_path", req.file_path, options.max_file_bytes);
    if (!content.ok()) return content.status();
    bytes = *std::move(content);
    input_sha = Sha256Hex(bytes);
    layout = "file";
    input = {{"source", "file"}, {"path", absl::StrCat(root->path(), "/", *rel)}};
  }
  input["sha256"] = input_sha;
  input["layout"] = layout;
  input["units_requested"] = scan::UnitsName(units);

  const std::string recipe_json = RecipeToJson(*recipe);
  const std::string id =
      absl::StrCat("sr-", Sha256Hex(absl::StrCat(kScanVersion, "\n", input_sha, "\n", layout, "\n",
                                                 recipe_json, "\n", scan::UnitsName(units)))
                              .substr(0, 32));
  ProcessOutcome out;
  out.scan_result_id = id;
  out.dir = absl::StrCat(ScansDir(options.data_dir), "/", id);
  // Reused: renew its lease first, so the janitor does not take it from under the job; gone
  // meanwhile (NOT_FOUND) means it is made anew.
  if (absl::Status touched = TouchArtifact(ScansDir(options.data_dir), id);
      fs::exists(out.dir + "/scan.json") && touched.ok()) {
    INKCELL_ASSIGN_OR_RETURN(out.scan, ReadStoredScanJson(out.dir));
    out.reused = true;
    return out;
  } else if (!touched.ok() && !absl::IsNotFound(touched)) {
    return touched;
  }

  const Clock::time_point t0 = Clock::now();
  CloudReadOptions read_options;
  read_options.max_points = options.max_points;
  PointCloud cloud;
  if (upload) {
    INKCELL_ASSIGN_OR_RETURN(
        bytes, ReadFileToString(
                   absl::StrCat(UploadsDir(options), "/", UploadKey(upload->scan_id), ".bin")));
    if (upload->layout == UploadLayout::kXyzF32Le) {
      INKCELL_ASSIGN_OR_RETURN(cloud, DecodeXyzF32(bytes));
    } else {
      absl::StatusOr<PointCloud> parsed = ParsePointCloud(bytes, read_options, upload->scan_id);
      if (!parsed.ok()) {
        return absl::Status(parsed.status().code(), absl::StrCat("scan_id: the uploaded file: ",
                                                                 parsed.status().message()));
      }
      cloud = *std::move(parsed);
    }
  } else {
    absl::StatusOr<PointCloud> parsed = ParsePointCloud(bytes, read_options, req.file_path);
    if (!parsed.ok()) {
      return absl::Status(parsed.status().code(),
                          absl::StrCat("file_path: ", parsed.status().message()));
    }
    cloud = *std::move(parsed);
  }
  bytes.clear();
  bytes.shrink_to_fit();
  input["points"] = cloud.size();

  scan::ScanOptions scan_options = scan::ScanOptions::ForRecipe(*recipe);
  scan_options.units = units;
  scan_options.max_points = options.max_points;
  INKCELL_ASSIGN_OR_RETURN(scan::ScanResult result, scan::RunScanStage(cloud, scan_options));

  // The service's own members beside the contract (scan_artifact.h).
  nlohmann::json j;
  j["scan_result_id"] = id;
  j["recipe_params"] = nlohmann::json::parse(recipe_json);
  j["input"] = std::move(input);
  j["files"] = {{"groove_B", "groove_B.ply"}, {"cleaned_B", "cleaned_B.ply"}};
  j["groove_frame"] = "B";
  j["groove_B_points"] = result.groove_B.size();
  INKCELL_RETURN_IF_ERROR(
      WriteResult(options.data_dir, id, result, scan::ScanArtifactJson(result, recipe->name, j)));
  out.compute_ms = MillisecondsSince(t0);
  // Read back what is stored, so a first call and its repeats answer the same.
  INKCELL_ASSIGN_OR_RETURN(out.scan, ReadStoredScanJson(out.dir));
  return out;
}

absl::StatusOr<StoredScan> LoadStoredScan(const std::string& data_dir, absl::string_view id) {
  if (!IsScanResultId(id)) {
    return absl::InvalidArgumentError(absl::StrCat("scan_result_id: '", id.substr(0, 80),
                                                   "' is not a scan result id (sr- + 32 hex)"));
  }
  const std::string dir = absl::StrCat(ScansDir(data_dir), "/", id);
  if (!fs::exists(dir + "/scan.json")) {
    return absl::NotFoundError(
        absl::StrCat("scan_result_id: '", id, "' is not a processed scan (ProcessScan it first)"));
  }
  StoredScan s;
  INKCELL_ASSIGN_OR_RETURN(s.scan, ReadJsonFile(dir + "/scan.json"));
  absl::StatusOr<scan::ScanArtifact> a = scan::ScanArtifactFromJson(s.scan);
  if (!a.ok()) return absl::DataLossError(absl::StrCat(dir, "/scan.json: ", a.status().message()));
  s.recipe = a->recipe;
  s.result = std::move(a->result);
  CloudReadOptions ro;
  ro.max_points = 500'000'000;
  for (auto [name, out] : {std::pair{"groove_B.ply", &s.result.groove_B},
                           std::pair{"cleaned_B.ply", &s.result.cleaned_B}}) {
    absl::StatusOr<PointCloud> cloud = ReadPointCloud(absl::StrCat(dir, "/", name), ro);
    if (!cloud.ok())
      return absl::DataLossError(absl::StrCat(dir, "/", name, ": ", cloud.status().message()));
    *out = std::move(cloud->points);
  }
  return s;
}

}  // namespace inkcell::scan_server
