#include "services/motion/ethercat/sdo_client.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/status_macros.h"
#include "services/motion/ethercat/mailbox.h"

namespace inkcell::ethercat {

std::string SlaveName(int position, std::uint16_t station) {
  return absl::StrFormat("slave %d (0x%04x)", position + 1, station);
}

absl::Status SdoClientOptions::Validate() const {
  if (timeout <= absl::ZeroDuration()) {
    return absl::InvalidArgumentError(
        absl::StrCat("sdo.timeout: ", absl::FormatDuration(timeout), " must be positive"));
  }
  if (poll_interval < absl::ZeroDuration()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "sdo.poll_interval: ", absl::FormatDuration(poll_interval), " must not be negative"));
  }
  if (frame_retries < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("sdo.frame_retries: ", frame_retries, " must not be negative"));
  }
  return absl::OkStatus();
}

SdoClient::SdoClient(DatagramLink& link, const SlaveInfo& slave, SdoClientOptions options)
    : link_(link), slave_(slave), options_(options) {}

std::string SdoClient::Name() const { return SlaveName(slave_.position, slave_.station); }

absl::Status SdoClient::WaitMailbox(std::uint16_t sm_status_reg, bool want_full,
                                    absl::string_view what) {
  Clock& clock = link_.clock();
  const std::int64_t deadline_ns = clock.NowNs() + absl::ToInt64Nanoseconds(options_.timeout);
  std::uint8_t status = 0;
  while (true) {
    INKCELL_ASSIGN_OR_RETURN(
        std::uint16_t wkc,
        link_.Read(Command::kFprd, Address(slave_.station, sm_status_reg),
                   std::span<std::uint8_t>(&status, 1), options_.frame_retries, what));
    if (wkc == 1 && ((status & sm::kStatusMailboxFull) != 0) == want_full) {
      return absl::OkStatus();
    }
    if (clock.NowNs() >= deadline_ns) {
      return absl::DeadlineExceededError(
          absl::StrCat(what, ": mailbox ", want_full ? "reply" : "empty", " not seen within ",
                       absl::FormatDuration(options_.timeout), " (SM status 0x", absl::Hex(status),
                       ", wkc ", wkc, ")"));
    }
    if (options_.poll_interval > absl::ZeroDuration()) {
      clock.SleepForNs(absl::ToInt64Nanoseconds(options_.poll_interval));
    }
  }
}

absl::StatusOr<std::vector<std::uint8_t>> SdoClient::Roundtrip(const std::vector<std::uint8_t>& sdo,
                                                               absl::string_view what) {
  if (!slave_.has_coe()) {
    return absl::FailedPreconditionError(absl::StrCat(what, ": the slave has no CoE mailbox"));
  }
  counter_ = static_cast<std::uint8_t>(counter_ % 7 + 1);
  CoeMailbox m;
  m.counter = counter_;
  m.service = coe::kSdoRequest;
  m.sdo = sdo;
  INKCELL_RETURN_IF_ERROR(EncodeCoeMailbox(m, slave_.mailbox_out_bytes, out_));
  INKCELL_RETURN_IF_ERROR(WaitMailbox(reg::Sm(0) + reg::kSmStatusByte, false, what));
  INKCELL_ASSIGN_OR_RETURN(
      std::uint16_t wkc,
      link_.Write(Command::kFpwr, Address(slave_.station, slave_.mailbox_out_start), out_,
                  options_.frame_retries, what));
  INKCELL_RETURN_IF_ERROR(CheckWkc(wkc, 1, absl::StrCat(what, ": mailbox write")));
  Clock& clock = link_.clock();
  const std::int64_t deadline_ns = clock.NowNs() + absl::ToInt64Nanoseconds(options_.timeout);
  in_.resize(slave_.mailbox_in_bytes);
  while (true) {
    INKCELL_RETURN_IF_ERROR(WaitMailbox(reg::Sm(1) + reg::kSmStatusByte, true, what));
    INKCELL_ASSIGN_OR_RETURN(
        wkc, link_.Read(Command::kFprd, Address(slave_.station, slave_.mailbox_in_start), in_,
                        options_.frame_retries, what));
    if (wkc == 1) {
      absl::StatusOr<CoeMailbox> reply = DecodeCoeMailbox(in_);
      if (!reply.ok()) {
        return absl::UnavailableError(absl::StrCat(what, ": ", reply.status().message()));
      }
      if (reply->service == coe::kSdoResponse || reply->service == coe::kSdoRequest) {
        if (reply->sdo.empty()) {
          return absl::UnavailableError(absl::StrCat(what, ": empty SDO response"));
        }
        return std::move(reply->sdo);
      }
      // An emergency or another service: not our answer, keep waiting.
    }
    if (clock.NowNs() >= deadline_ns) {
      return absl::DeadlineExceededError(
          absl::StrCat(what, ": no SDO response within ", absl::FormatDuration(options_.timeout)));
    }
  }
}

absl::Status SdoClient::AbortStatus(absl::string_view what, std::span<const std::uint8_t> reply) {
  const std::uint32_t code = reply.size() >= 8 ? GetU32(reply.data() + 4) : 0;
  last_abort_ = code;
  return absl::FailedPreconditionError(
      absl::StrFormat("%s aborted: 0x%08x %s", std::string(what), code, SdoAbortText(code)));
}

absl::Status SdoClient::Download(std::uint16_t index, std::uint8_t subindex,
                                 std::span<const std::uint8_t> data, bool segmented) {
  last_abort_.reset();
  const std::string what = absl::StrFormat("%s SDO download 0x%04x:%02x", Name(), index, subindex);
  if (data.empty()) return absl::InvalidArgumentError(absl::StrCat(what, ": no data"));
  if (!segmented && data.size() <= sdo::kExpeditedMax) {
    INKCELL_ASSIGN_OR_RETURN(std::vector<std::uint8_t> r,
                             Roundtrip(SdoDownloadExpedited(index, subindex, data), what));
    if (sdo::Ccs(r[0]) == sdo::kCcsAbort) return AbortStatus(what, r);
    if (sdo::Ccs(r[0]) != sdo::Ccs(sdo::kDownloadResponse)) {  // bits 0–4 reserved
      return absl::UnavailableError(
          absl::StrCat(what, ": unexpected response command 0x", absl::Hex(r[0])));
    }
    return absl::OkStatus();
  }
  // Normal transfer: init (with as much data as fits unless segmented), then segments.
  const std::size_t overhead = mbx::kHeaderBytes + coe::kHeaderBytes;
  const std::size_t init_room = slave_.mailbox_out_bytes - overhead - sdo::kInitHeaderBytes - 4;
  const std::size_t seg_room = slave_.mailbox_out_bytes - overhead - 1;
  const std::size_t first = segmented ? 0 : std::min(data.size(), init_room);
  INKCELL_ASSIGN_OR_RETURN(
      std::vector<std::uint8_t> r,
      Roundtrip(SdoDownloadNormal(index, subindex, static_cast<std::uint32_t>(data.size()),
                                  data.first(first)),
                what));
  if (sdo::Ccs(r[0]) == sdo::kCcsAbort) return AbortStatus(what, r);
  if (sdo::Ccs(r[0]) != sdo::Ccs(sdo::kDownloadResponse)) {  // bits 0–4 reserved
    return absl::UnavailableError(
        absl::StrCat(what, ": unexpected response command 0x", absl::Hex(r[0])));
  }
  std::size_t sent = first;
  bool toggle = false;
  while (sent < data.size()) {
    const std::size_t n = std::min(seg_room, data.size() - sent);
    const bool last = sent + n == data.size();
    INKCELL_ASSIGN_OR_RETURN(r, Roundtrip(SdoDownloadSegment(toggle, last, data.subspan(sent, n)),
                                          absl::StrCat(what, " segment")));
    if (sdo::Ccs(r[0]) == sdo::kCcsAbort) return AbortStatus(what, r);
    if ((r[0] & 0xE0) != sdo::kDownloadSegmentResponse || ((r[0] & sdo::kToggle) != 0) != toggle) {
      return absl::UnavailableError(absl::StrCat(what, ": unexpected segment response 0x",
                                                 absl::Hex(r[0]), " (toggle ", toggle, ")"));
    }
    sent += n;
    toggle = !toggle;
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::uint8_t>> SdoClient::Upload(std::uint16_t index,
                                                            std::uint8_t subindex) {
  last_abort_.reset();
  const std::string what = absl::StrFormat("%s SDO upload 0x%04x:%02x", Name(), index, subindex);
  INKCELL_ASSIGN_OR_RETURN(std::vector<std::uint8_t> r,
                           Roundtrip(SdoUploadRequest(index, subindex), what));
  if (sdo::Ccs(r[0]) == sdo::kCcsAbort) return AbortStatus(what, r);
  if (sdo::Ccs(r[0]) != sdo::kCcsUploadInit) {
    return absl::UnavailableError(
        absl::StrCat(what, ": unexpected response command 0x", absl::Hex(r[0])));
  }
  if (r[0] & 0x02) {  // expedited
    absl::StatusOr<std::vector<std::uint8_t>> d = SdoExpeditedData(r);
    if (!d.ok()) return absl::UnavailableError(absl::StrCat(what, ": ", d.status().message()));
    return d;
  }
  if (r.size() < 8) {
    return absl::UnavailableError(
        absl::StrCat(what, ": normal upload response of ", r.size(), " bytes has no size"));
  }
  const std::uint32_t size = GetU32(r.data() + 4);
  if (size > (1u << 20)) {
    return absl::UnavailableError(absl::StrCat(what, ": object size ", size, " is implausible"));
  }
  std::vector<std::uint8_t> data(r.begin() + 8, r.end());
  if (data.size() >= size) {
    data.resize(size);
    return data;
  }
  bool toggle = false;
  for (int segment = 0;; ++segment) {
    INKCELL_ASSIGN_OR_RETURN(
        r, Roundtrip(SdoUploadSegmentRequest(toggle), absl::StrCat(what, " segment")));
    if (sdo::Ccs(r[0]) == sdo::kCcsAbort) return AbortStatus(what, r);
    if (sdo::Ccs(r[0]) != 0 || ((r[0] & sdo::kToggle) != 0) != toggle) {
      return absl::UnavailableError(absl::StrCat(what, ": unexpected segment response 0x",
                                                 absl::Hex(r[0]), " (toggle ", toggle, ")"));
    }
    std::span<const std::uint8_t> seg = SdoSegmentData(r);
    data.insert(data.end(), seg.begin(), seg.end());
    if (data.size() > size) {
      return absl::UnavailableError(
          absl::StrCat(what, ": segments carry ", data.size(), " bytes, the object has ", size));
    }
    if (r[0] & sdo::kLastSegment) break;
    toggle = !toggle;
  }
  if (data.size() != size) {
    return absl::UnavailableError(
        absl::StrCat(what, ": got ", data.size(), " bytes, the object has ", size));
  }
  return data;
}

}  // namespace inkcell::ethercat
