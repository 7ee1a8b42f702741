// One of the few translation units that include OpenCV (imgcodecs).
#include "services/inspection/core/image_io.h"

#include <fcntl.h>
#include <unistd.h>

#include <cstdio>
#include <cstring>
#include <mutex>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/file_util.h"
#include "opencv2/core.hpp"
#include "opencv2/imgcodecs.hpp"
#include "opencv2/imgproc.hpp"

namespace inkcell::inspection {
namespace {

enum class Format { kUnknown, kPng, kJpeg, kTiff };

Format Sniff(absl::string_view d) {
  auto starts = [&](const char* sig, std::size_t n) {
    return d.size() >= n && std::memcmp(d.data(), sig, n) == 0;
  };
  if (starts("\x89PNG\r\n\x1a\n", 8)) return Format::kPng;
  if (starts("\xff\xd8\xff", 3)) return Format::kJpeg;
  if (starts("II*\0", 4) || starts("MM\0*", 4)) return Format::kTiff;
  return Format::kUnknown;
}

std::uint32_t Be32(const unsigned char* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
         p[3];
}

// The size a PNG declares in its IHDR chunk, checked before anything is allocated.
absl::Status CheckPngHeader(absl::string_view d, absl::string_view name,
                            const PhotoReadOptions& o) {
  if (d.size() < 33)
    return absl::InvalidArgumentError(absl::StrCat(name, ": truncated PNG header"));
  const auto* u = reinterpret_cast<const unsigned char*>(d.data());
  if (std::memcmp(u + 12, "IHDR", 4) != 0) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": PNG without an IHDR chunk"));
  }
  const std::uint32_t w = Be32(u + 16), h = Be32(u + 20);
  if (w == 0 || h == 0 || static_cast<std::int64_t>(w) * h > o.max_pixels) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": PNG declares ", w, " x ", h,
                                                   " pixels (limit ", o.max_pixels, " pixels)"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status PhotoReadOptions::Validate() const {
  if (max_pixels < 1) return absl::InvalidArgumentError(absl::StrCat("max_pixels ", max_pixels));
  if (max_file_bytes < 1) {
    return absl::InvalidArgumentError(absl::StrCat("max_file_bytes ", max_file_bytes));
  }
  if (min_side < 1) return absl::InvalidArgumentError(absl::StrCat("min_side ", min_side));
  return absl::OkStatus();
}

absl::StatusOr<Photo> DecodePhoto(absl::string_view data, absl::string_view name,
                                  const PhotoReadOptions& o) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  if (data.empty()) return absl::InvalidArgumentError(absl::StrCat(name, ": empty file"));
  if (static_cast<std::int64_t>(data.size()) > o.max_file_bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": ", data.size(), " bytes (limit ", o.max_file_bytes, ")"));
  }
  const Format f = Sniff(data);
  if (f == Format::kUnknown) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": not a PNG, JPEG or TIFF image (unknown file signature)"));
  }
  if (f == Format::kPng) {
    if (absl::Status s = CheckPngHeader(data, name, o); !s.ok()) return s;
  }
  cv::Mat m;
  try {
    const cv::Mat buf(1, static_cast<int>(data.size()), CV_8U, const_cast<char*>(data.data()));
    // libpng's (and libtiff's) default error handlers print their own line to stderr before
    // OpenCV gives up, and OpenCV offers no way to install ours: stderr points at /dev/null
    // while the decoder runs (serialised, so one decode does not restore another's), and the
    // one-line error below is the only output.
    static std::mutex quiet_mutex;
    std::lock_guard<std::mutex> lock(quiet_mutex);
    std::fflush(stderr);
    const int saved = ::dup(STDERR_FILENO);
    const int devnull = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
    if (saved >= 0 && devnull >= 0) ::dup2(devnull, STDERR_FILENO);
    struct Restore {
      int saved, devnull;
      ~Restore() {
        if (saved >= 0) {
          ::dup2(saved, STDERR_FILENO);
          ::close(saved);
        }
        if (devnull >= 0) ::close(devnull);
      }
    } restore{saved, devnull};
    m = cv::imdecode(buf, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": corrupt image (", e.what(), ")"));
  }
  if (m.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": corrupt or truncated image (the decoder could not read it)"));
  }
  if (m.dims != 2) return absl::InvalidArgumentError(absl::StrCat(name, ": not a 2-D image"));
  if (static_cast<std::int64_t>(m.cols) * m.rows > o.max_pixels) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": ", m.cols, " x ", m.rows, " pixels (limit ", o.max_pixels, ")"));
  }
  if (m.cols < o.min_side || m.rows < o.min_side) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": image ", m.cols, " x ", m.rows,
                                                   " is smaller than ", o.min_side, " pixels"));
  }
  if (m.depth() != CV_8U && m.depth() != CV_16U) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": unsupported sample type (only 8- and 16-bit unsigned)"));
  }
  cv::Mat out;
  try {
    switch (m.channels()) {
      case 1:
        out = m;
        break;
      case 3:
        cv::cvtColor(m, out, cv::COLOR_BGR2RGB);
        break;
      case 4:
        cv::cvtColor(m, out, cv::COLOR_BGRA2RGB);
        break;
      case 2: {  // grey + alpha
        std::vector<cv::Mat> planes;
        cv::split(m, planes);
        out = planes[0];
        break;
      }
      default:
        return absl::InvalidArgumentError(
            absl::StrCat(name, ": ", m.channels(), " channels (need 1, 3 or 4)"));
    }
  } catch (const cv::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(name, ": cannot convert (", e.what(), ")"));
  }
  Photo p = MakePhoto(out.cols, out.rows, out.channels(), out.depth() == CV_16U ? 16 : 8);
  const std::size_t row = p.row_bytes();
  for (int y = 0; y < out.rows; ++y) {
    std::memcpy(p.data.data() + y * row, out.ptr(y), row);
  }
  return p;
}

absl::StatusOr<Photo> ReadPhoto(const std::string& path, const PhotoReadOptions& o) {
  absl::StatusOr<std::string> bytes =
      ReadFileToString(path, static_cast<std::size_t>(std::max<std::int64_t>(1, o.max_file_bytes)));
  if (!bytes.ok()) return bytes.status();
  return DecodePhoto(*bytes, path, o);
}

absl::StatusOr<std::string> EncodePhoto(const Photo& photo, absl::string_view format) {
  if (absl::Status s = photo.Validate(); !s.ok()) return s;
  const std::string f = absl::AsciiStrToLower(format);
  std::string ext;
  std::vector<int> params;
  if (f == "png") {
    ext = ".png";
    params = {cv::IMWRITE_PNG_COMPRESSION, 1};
  } else if (f == "jpg" || f == "jpeg") {
    if (photo.bit_depth != 8) {
      return absl::InvalidArgumentError("JPEG needs an 8-bit image, got bit_depth 16");
    }
    ext = ".jpg";
    params = {cv::IMWRITE_JPEG_QUALITY, 95};
  } else if (f == "tif" || f == "tiff") {
    ext = ".tiff";
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("image format '", format, "' is not png, jpg or tiff"));
  }
  const int type = CV_MAKETYPE(photo.bit_depth == 16 ? CV_16U : CV_8U, photo.channels);
  const cv::Mat view(photo.height, photo.width, type, const_cast<std::uint8_t*>(photo.data.data()));
  std::vector<unsigned char> buf;
  try {
    cv::Mat bgr;
    if (photo.channels == 3) {
      cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);
    } else {
      bgr = view;
    }
    if (!cv::imencode(ext, bgr, buf, params)) {
      return absl::InternalError(absl::StrCat("cannot encode ", f));
    }
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat("cannot encode ", f, ": ", e.what()));
  }
  return std::string(buf.begin(), buf.end());
}

absl::Status WritePhoto(const std::string& path, const Photo& photo) {
  const std::size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || path.find('/', dot) != std::string::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat("image path '", path, "' has no extension (.png, .jpg or .tiff)"));
  }
  absl::StatusOr<std::string> bytes = EncodePhoto(photo, path.substr(dot + 1));
  if (!bytes.ok()) return bytes.status();
  return WriteFileAtomic(path, *bytes);
}

}  // namespace inkcell::inspection
