// The CoE SDO server of a simulated drive: expedited and normal (segmented) download and
// upload with toggle checking and CiA 301 aborts, on top of an ObjectDictionary. It works on
// the SDO bytes of one CoE message (the mailbox framing is the caller's); one transfer at a time.
//
// Uploads of more than 4 bytes answer the init request with the complete size only and send
// the data in upload segments of `segment_bytes` (default 7, the classic segment size), so a
// master must implement the segmented upload. Downloads accept the data in the init message
// (SOEM style, as many bytes as fit) and/or in following segments.
//
//   SdoServer server(od);
//   std::vector<std::uint8_t> reply = server.Handle(request_sdo, ethercat::AlState::kPreOp);
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "services/motion/ethercat/registers.h"
#include "sim/ecat/object_dictionary.h"

namespace inkcell::ecat_sim {

class SdoServer {
 public:
  /// `segment_bytes`: data bytes per upload segment, 1..(mailbox size − 9).
  explicit SdoServer(ObjectDictionary& od, std::size_t segment_bytes = 7)
      : od_(od), segment_bytes_(segment_bytes) {}

  /// Handles one SDO request in AL state `state`; returns the response's SDO bytes (empty
  /// after a client abort, which needs no answer).
  std::vector<std::uint8_t> Handle(std::span<const std::uint8_t> sdo, ethercat::AlState state);

  /// Drops any transfer in progress (mailbox reset, INIT).
  void Reset() { mode_ = Mode::kIdle; }

  /// True while a segmented transfer is in progress (tests).
  bool busy() const { return mode_ != Mode::kIdle; }

 private:
  enum class Mode { kIdle, kDownload, kUpload };
  std::vector<std::uint8_t> Abort(std::uint32_t code);
  std::vector<std::uint8_t> DownloadInit(std::span<const std::uint8_t> sdo,
                                         ethercat::AlState state);
  std::vector<std::uint8_t> DownloadSegment(std::span<const std::uint8_t> sdo,
                                            ethercat::AlState state);
  std::vector<std::uint8_t> UploadInit(std::span<const std::uint8_t> sdo);
  std::vector<std::uint8_t> UploadSegment(std::span<const std::uint8_t> sdo);

  ObjectDictionary& od_;
  std::size_t segment_bytes_;
  Mode mode_ = Mode::kIdle;
  std::uint16_t index_ = 0;
  std::uint8_t sub_ = 0;
  bool toggle_ = false;            // expected toggle of the next segment
  std::vector<std::uint8_t> buf_;  // download: received so far; upload: the value
  std::size_t complete_ = 0;       // download: announced size
  std::size_t offset_ = 0;         // upload: bytes sent
};

}  // namespace inkcell::ecat_sim
