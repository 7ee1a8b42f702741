// The CoE mailbox codec shared by the master's SDO client and the simulator's SDO server:
// mailbox header (length, address, priority, type, counter), CoE header (number, service) and
// the SDO bytes, plus builders for the SDO messages of ETG.1000.6 (expedited, normal and
// segmented transfers, abort). The transfer logic (segment toggling, timeouts) lives with the
// client and the server; this file only turns messages into bytes and back.
//
//   CoeMailbox m;  m.counter = 1;  m.service = coe::kSdoRequest;
//   m.sdo = SdoUploadRequest(obj::kStatusword, 0);
//   std::vector<std::uint8_t> bytes;
//   INKCELL_RETURN_IF_ERROR(EncodeCoeMailbox(m, /*mailbox_size=*/128, bytes));
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "services/motion/ethercat/registers.h"

namespace inkcell::ethercat {

/// One CoE mailbox message.
struct CoeMailbox {
  std::uint16_t address = 0;                ///< station address of the source (0 = master)
  std::uint8_t priority = 0;                ///< bits 6–7 of the channel/priority byte
  std::uint8_t counter = 0;                 ///< 1..7 (0 = not used); a repeated counter is a retry
  std::uint8_t service = coe::kSdoRequest;  ///< coe::kSdoRequest, kSdoResponse, kEmergency
  std::uint16_t number = 0;                 ///< CoE number field (bits 0–8)
  std::vector<std::uint8_t> sdo;            ///< the SDO bytes: command specifier first
};

/// Encodes header + CoE header + SDO bytes into `out`, padded with zeros to `mailbox_size`
/// (the SM0/SM1 length: the master writes the whole mailbox). INVALID_ARGUMENT when the message
/// does not fit or the counter is above 7.
absl::Status EncodeCoeMailbox(const CoeMailbox& m, std::size_t mailbox_size,
                              std::vector<std::uint8_t>& out);

/// Decodes a mailbox read from SM1 (or written to SM0). INVALID_ARGUMENT for fewer than 8 bytes,
/// a length beyond the buffer or shorter than the CoE header, or a type other than CoE
/// (a mailbox error reply, type 0, is reported with its error code as FAILED_PRECONDITION).
absl::StatusOr<CoeMailbox> DecodeCoeMailbox(std::span<const std::uint8_t> bytes);

/// SDO command specifiers (first SDO byte).
namespace sdo {
inline constexpr std::uint8_t kDownloadInitNormal = 0x21;  ///< + u32 size + data
inline constexpr std::uint8_t kDownloadResponse = 0x60;
inline constexpr std::uint8_t kDownloadSegmentResponse = 0x20;  ///< | toggle << 4
inline constexpr std::uint8_t kUploadRequest = 0x40;
inline constexpr std::uint8_t kUploadSegmentRequest = 0x60;  ///< | toggle << 4 (no index)
inline constexpr std::uint8_t kUploadResponseNormal = 0x41;  ///< + u32 size + data
inline constexpr std::uint8_t kAbort = 0x80;
inline constexpr std::uint8_t kToggle = 0x10;
inline constexpr std::uint8_t kLastSegment = 0x01;
/// Client command specifier (bits 5–7).
constexpr std::uint8_t Ccs(std::uint8_t command) { return command >> 5; }
inline constexpr std::uint8_t kCcsDownloadSegment = 0;
inline constexpr std::uint8_t kCcsDownloadInit = 1;
inline constexpr std::uint8_t kCcsUploadInit = 2;
inline constexpr std::uint8_t kCcsUploadSegment = 3;
inline constexpr std::uint8_t kCcsAbort = 4;
/// Expedited transfers carry at most this many bytes.
inline constexpr std::size_t kExpeditedMax = 4;
/// Bytes of an SDO init message before its data: command, index u16, subindex.
inline constexpr std::size_t kInitHeaderBytes = 4;

/// Common abort codes (ETG.1000.6 / CiA 301).
inline constexpr std::uint32_t kAbortToggle = 0x05030000;
inline constexpr std::uint32_t kAbortTimeout = 0x05040000;
inline constexpr std::uint32_t kAbortUnknownCommand = 0x05040001;
inline constexpr std::uint32_t kAbortUnsupportedAccess = 0x06010000;
inline constexpr std::uint32_t kAbortWriteOnly = 0x06010001;
inline constexpr std::uint32_t kAbortReadOnly = 0x06010002;
inline constexpr std::uint32_t kAbortNoObject = 0x06020000;
inline constexpr std::uint32_t kAbortLengthMismatch = 0x06070010;
inline constexpr std::uint32_t kAbortNoSubindex = 0x06090011;
inline constexpr std::uint32_t kAbortValueRange = 0x06090030;
inline constexpr std::uint32_t kAbortGeneral = 0x08000000;
inline constexpr std::uint32_t kAbortStateForbids = 0x08000022;
}  // namespace sdo
/// Text of an SDO abort code ("object does not exist in the object dictionary", ...).
const char* SdoAbortText(std::uint32_t code);

/// Builders for SDO messages. Index and subindex address the object; data is little-endian.
/// Expedited download of 1–4 bytes (command 0x2F/0x2B/0x27/0x23).
std::vector<std::uint8_t> SdoDownloadExpedited(std::uint16_t index, std::uint8_t subindex,
                                               std::span<const std::uint8_t> data);
/// Normal (segmented) download start: complete size, then the first `first.size()` bytes.
std::vector<std::uint8_t> SdoDownloadNormal(std::uint16_t index, std::uint8_t subindex,
                                            std::uint32_t complete_size,
                                            std::span<const std::uint8_t> first);
/// Download segment: toggle bit, last flag and the segment's bytes (≥ 7 bytes use n = 0).
std::vector<std::uint8_t> SdoDownloadSegment(bool toggle, bool last,
                                             std::span<const std::uint8_t> data);
std::vector<std::uint8_t> SdoDownloadResponse(std::uint16_t index, std::uint8_t subindex);
std::vector<std::uint8_t> SdoDownloadSegmentResponse(bool toggle);
std::vector<std::uint8_t> SdoUploadRequest(std::uint16_t index, std::uint8_t subindex);
std::vector<std::uint8_t> SdoUploadSegmentRequest(bool toggle);
/// Expedited upload response with 1–4 bytes (command 0x4F/0x4B/0x47/0x43).
std::vector<std::uint8_t> SdoUploadExpeditedResponse(std::uint16_t index, std::uint8_t subindex,
                                                     std::span<const std::uint8_t> data);
/// Normal upload response: complete size, then the first bytes.
std::vector<std::uint8_t> SdoUploadNormalResponse(std::uint16_t index, std::uint8_t subindex,
                                                  std::uint32_t complete_size,
                                                  std::span<const std::uint8_t> first);
/// Upload segment response (server → client).
std::vector<std::uint8_t> SdoUploadSegmentResponse(bool toggle, bool last,
                                                   std::span<const std::uint8_t> data);
std::vector<std::uint8_t> SdoAbortMessage(std::uint16_t index, std::uint8_t subindex,
                                          std::uint32_t code);

/// Index/subindex of an init or abort message (bytes 1–3); INVALID_ARGUMENT when shorter.
absl::Status SdoIndex(std::span<const std::uint8_t> sdo, std::uint16_t& index,
                      std::uint8_t& subindex);
/// Data of an expedited init message (download request or upload response): 1–4 bytes from the
/// size bits, or all 4 when size is not indicated. INVALID_ARGUMENT for a short message or a
/// non-expedited command.
absl::StatusOr<std::vector<std::uint8_t>> SdoExpeditedData(std::span<const std::uint8_t> sdo);
/// Data of a segment message (download segment or upload segment response): the bytes after the
/// command, 7 − n of them when the message is 8 bytes long and n is set, otherwise all of them.
std::span<const std::uint8_t> SdoSegmentData(std::span<const std::uint8_t> sdo);

}  // namespace inkcell::ethercat
