// The CoE SDO client of the master: expedited and segmented uploads and downloads to one
// slave's mailbox (SM0 written whole once it is empty, SM1 polled and read back), with the
// mailbox counter 1..7, timeouts and SDO aborts surfaced as a status carrying the abort code
// and its text.
//
//   SdoClient sdo(link, slave_info);
//   INKCELL_RETURN_IF_ERROR(sdo.Download(0x6060, 0, std::vector<std::uint8_t>{8}));
//   INKCELL_ASSIGN_OR_RETURN(std::vector<std::uint8_t> name, sdo.Upload(0x1008, 0));
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "services/motion/ethercat/bus.h"
#include "services/motion/ethercat/datagram_link.h"

namespace inkcell::ethercat {

struct SdoClientOptions {
  absl::Duration timeout = absl::Milliseconds(500);        ///< per SDO message round trip
  absl::Duration poll_interval = absl::Microseconds(200);  ///< between SM1 status polls
  int frame_retries = 3;  ///< retries of one lost frame (register access)
  absl::Status Validate() const;
};

class SdoClient {
 public:
  /// `link` must outlive the client; `slave` must have a CoE mailbox.
  SdoClient(DatagramLink& link, const SlaveInfo& slave, SdoClientOptions options = {});

  /// Writes `data` to index:subindex: expedited for 1–4 bytes unless `segmented`, else a
  /// normal transfer and download segments (a `segmented` transfer puts no data in the init
  /// message, so even 2 bytes go as one segment). FAILED_PRECONDITION for an abort:
  /// "slave 3 (0x1003) SDO download 0x6060:00 aborted: 0x06090030 value range of parameter
  /// exceeded"; DEADLINE_EXCEEDED when no answer in time; UNAVAILABLE for an unexpected reply.
  absl::Status Download(std::uint16_t index, std::uint8_t subindex,
                        std::span<const std::uint8_t> data, bool segmented = false);
  /// Reads index:subindex (expedited, normal or segmented as the slave answers).
  absl::StatusOr<std::vector<std::uint8_t>> Upload(std::uint16_t index, std::uint8_t subindex);

  /// The abort code of the last failed transfer (nullopt when it was not an abort).
  std::optional<std::uint32_t> last_abort() const { return last_abort_; }

 private:
  // Sends one CoE request and returns the SDO bytes of the slave's response (emergencies and
  // replies with a repeated counter are skipped).
  absl::StatusOr<std::vector<std::uint8_t>> Roundtrip(const std::vector<std::uint8_t>& sdo,
                                                      absl::string_view what);
  absl::Status WaitMailbox(std::uint16_t sm_status_reg, bool want_full, absl::string_view what);
  absl::Status AbortStatus(absl::string_view what, std::span<const std::uint8_t> reply);
  std::string Name() const;

  DatagramLink& link_;
  SlaveInfo slave_;
  SdoClientOptions options_;
  std::uint8_t counter_ = 0;
  std::optional<std::uint32_t> last_abort_;
  std::vector<std::uint8_t> out_;
  std::vector<std::uint8_t> in_;
};

/// "slave 3 (0x1003)" for the slave at chain position `position` (0-based).
std::string SlaveName(int position, std::uint16_t station);

}  // namespace inkcell::ethercat
