// Fuzzes the CoE mailbox decoder and the SDO field readers (services/motion/ethercat/mailbox.h):
// DecodeCoeMailbox, then SdoIndex, SdoExpeditedData and SdoSegmentData on its SDO bytes (what the
// master's SDO client and the simulator's SDO server do with a reply or a request).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "services/motion/ethercat/frame.h"
#include "services/motion/ethercat/mailbox.h"

namespace ec = inkcell::ethercat;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> bytes(data, size);
  absl::StatusOr<ec::CoeMailbox> m = ec::DecodeCoeMailbox(bytes);
  // The SDO readers also get raw bytes: the server applies them to what a master wrote.
  const std::span<const std::uint8_t> sdo = m.ok() ? std::span<const std::uint8_t>(m->sdo) : bytes;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  (void)ec::SdoIndex(sdo, index, subindex);
  absl::StatusOr<std::vector<std::uint8_t>> expedited = ec::SdoExpeditedData(sdo);
  if (expedited.ok() && expedited->size() > ec::sdo::kExpeditedMax) std::abort();
  const std::span<const std::uint8_t> segment = ec::SdoSegmentData(sdo);
  if (!segment.empty() &&
      (segment.data() < sdo.data() || segment.data() + segment.size() > sdo.data() + sdo.size())) {
    std::abort();
  }
  if (sdo.size() >= 8) (void)ec::SdoAbortText(ec::GetU32(sdo.data() + 4));
  if (!m.ok()) return 0;
  // What was decoded encodes again into a mailbox of the same size.
  std::vector<std::uint8_t> out;
  if (m->counter <= 7 && ec::EncodeCoeMailbox(*m, size, out).ok() && out.size() != size) {
    std::abort();
  }
  return 0;
}
