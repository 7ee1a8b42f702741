#include "sim/ecat/sdo_server.h"

#include <algorithm>

#include "services/motion/ethercat/frame.h"
#include "services/motion/ethercat/mailbox.h"

namespace inkcell::ecat_sim {

namespace e = ::inkcell::ethercat;
namespace sdo = ::inkcell::ethercat::sdo;

std::vector<std::uint8_t> SdoServer::Abort(std::uint32_t code) {
  mode_ = Mode::kIdle;
  return e::SdoAbortMessage(index_, sub_, code);
}

std::vector<std::uint8_t> SdoServer::Handle(std::span<const std::uint8_t> msg, e::AlState state) {
  if (msg.empty()) return Abort(sdo::kAbortUnknownCommand);
  switch (sdo::Ccs(msg[0])) {
    case sdo::kCcsDownloadInit:
      return DownloadInit(msg, state);
    case sdo::kCcsDownloadSegment:
      return DownloadSegment(msg, state);
    case sdo::kCcsUploadInit:
      return UploadInit(msg);
    case sdo::kCcsUploadSegment:
      return UploadSegment(msg);
    case sdo::kCcsAbort:
      mode_ = Mode::kIdle;
      return {};
    default:
      return Abort(sdo::kAbortUnknownCommand);
  }
}

std::vector<std::uint8_t> SdoServer::DownloadInit(std::span<const std::uint8_t> msg,
                                                  e::AlState state) {
  mode_ = Mode::kIdle;  // a new init ends any transfer in progress
  if (!e::SdoIndex(msg, index_, sub_).ok() || msg.size() < 8) {
    return Abort(sdo::kAbortUnknownCommand);
  }
  const std::uint8_t cmd = msg[0];
  if (cmd & 0x10) return Abort(sdo::kAbortUnsupportedAccess);  // complete access
  if (cmd & 0x02) {                                            // expedited
    const bool size_known = (cmd & 0x01) != 0;
    const std::size_t n = size_known ? 4 - ((cmd >> 2) & 0x03) : 4;
    const std::uint32_t code = od_.Write(index_, sub_, msg.subspan(4, n), state, size_known);
    if (code != 0) return Abort(code);
    return e::SdoDownloadResponse(index_, sub_);
  }
  // Normal transfer: complete size, then as much data as the message carries.
  const std::size_t complete = e::GetU32(msg.data() + 4);
  const std::span<const std::uint8_t> first = msg.subspan(8);
  const OdEntry* en = od_.Find(index_, sub_);
  if (en == nullptr) {
    return Abort(od_.HasIndex(index_) ? sdo::kAbortNoSubindex : sdo::kAbortNoObject);
  }
  if (en->access == OdAccess::kReadOnly) return Abort(sdo::kAbortReadOnly);
  if (en->type == OdType::kString && complete > en->max_size) return Abort(kAbortLengthTooHigh);
  if (en->type != OdType::kString && complete != OdTypeSize(en->type)) {
    return Abort(sdo::kAbortLengthMismatch);
  }
  if (first.size() >= complete) {
    const std::uint32_t code = od_.Write(index_, sub_, first.first(complete), state);
    if (code != 0) return Abort(code);
    return e::SdoDownloadResponse(index_, sub_);
  }
  mode_ = Mode::kDownload;
  buf_.assign(first.begin(), first.end());
  complete_ = complete;
  toggle_ = false;
  return e::SdoDownloadResponse(index_, sub_);
}

std::vector<std::uint8_t> SdoServer::DownloadSegment(std::span<const std::uint8_t> msg,
                                                     e::AlState state) {
  if (mode_ != Mode::kDownload) return Abort(sdo::kAbortUnknownCommand);
  const bool toggle = (msg[0] & sdo::kToggle) != 0;
  if (toggle != toggle_) return Abort(sdo::kAbortToggle);
  const std::span<const std::uint8_t> data = e::SdoSegmentData(msg);
  buf_.insert(buf_.end(), data.begin(), data.end());
  if (buf_.size() > complete_) return Abort(kAbortLengthTooHigh);
  const bool last = (msg[0] & sdo::kLastSegment) != 0;
  toggle_ = !toggle_;
  if (!last) return e::SdoDownloadSegmentResponse(toggle);
  mode_ = Mode::kIdle;
  if (buf_.size() != complete_) return Abort(sdo::kAbortLengthMismatch);
  const std::uint32_t code = od_.Write(index_, sub_, buf_, state);
  if (code != 0) return Abort(code);
  return e::SdoDownloadSegmentResponse(toggle);
}

std::vector<std::uint8_t> SdoServer::UploadInit(std::span<const std::uint8_t> msg) {
  mode_ = Mode::kIdle;
  if (!e::SdoIndex(msg, index_, sub_).ok()) return Abort(sdo::kAbortUnknownCommand);
  if (msg[0] & 0x10) return Abort(sdo::kAbortUnsupportedAccess);  // complete access
  std::vector<std::uint8_t> value;
  if (const std::uint32_t code = od_.Read(index_, sub_, value); code != 0) return Abort(code);
  if (!value.empty() && value.size() <= sdo::kExpeditedMax) {
    return e::SdoUploadExpeditedResponse(index_, sub_, value);
  }
  const auto size = static_cast<std::uint32_t>(value.size());
  if (value.empty()) return e::SdoUploadNormalResponse(index_, sub_, 0, {});
  mode_ = Mode::kUpload;
  buf_ = std::move(value);
  offset_ = 0;
  toggle_ = false;
  return e::SdoUploadNormalResponse(index_, sub_, size, {});
}

std::vector<std::uint8_t> SdoServer::UploadSegment(std::span<const std::uint8_t> msg) {
  if (mode_ != Mode::kUpload) return Abort(sdo::kAbortUnknownCommand);
  const bool toggle = (msg[0] & sdo::kToggle) != 0;
  if (toggle != toggle_) return Abort(sdo::kAbortToggle);
  const std::size_t n = std::min(segment_bytes_, buf_.size() - offset_);
  const std::span<const std::uint8_t> chunk(buf_.data() + offset_, n);
  offset_ += n;
  const bool last = offset_ >= buf_.size();
  toggle_ = !toggle_;
  std::vector<std::uint8_t> reply = e::SdoUploadSegmentResponse(toggle, last, chunk);
  if (last) mode_ = Mode::kIdle;
  return reply;
}

}  // namespace inkcell::ecat_sim
