// A simulated CiA 402 servo drive on the bus: an EmulatedEsc with a CoE mailbox (SM0 0x1000 /
// SM1 0x1080, 128 bytes each), an object dictionary (identity, PDO mapping and assignment,
// CiA 402 objects, axis name), its SDO server and SDO Information service (CoE service 8,
// fragmented when longer than the mailbox), and the Cia402Drive model. Process data follow
// the PDO mapping the master wrote in PRE-OP (default RxPDO 0x1600 = controlword + target,
// 6 bytes; TxPDO 0x1A00 = statusword + position actual + following error actual, 10 bytes); the
// SAFE-OP request is refused with 0x001D/0x001E when SM2/SM3 disagree with it, and OP with
// 0x0030 when 0x1C32:01 asks for DC SYNC0 (2, the default) but SYNC0 is not active (0x0981 = 3,
// 0x09A0 ≠ 0); free run (0) and SM-synchronous (1) go to OP without DC, the model then running
// on the 0x1C32:02 cycle. The model advances one SYNC0
// cycle per Cycle() (one per LRW), with outputs applied only in OP.
//
//   DriveSlave d(/*position=*/0, SimOptions{});
//   d.od().GetInt(0x6041, 0);   // statusword
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "sim/ecat/cia402_drive.h"
#include "sim/ecat/esc.h"
#include "sim/ecat/object_dictionary.h"
#include "sim/ecat/sdo_server.h"
#include "sim/ecat/sim_options.h"

namespace inkcell::ecat_sim {

/// Identity of the simulated drives and I/O slaves (the contract's ESI).
inline constexpr std::uint32_t kVendorId = 0x00000ACE;
inline constexpr std::uint32_t kDriveProductCode = 0x00402001;
inline constexpr std::uint32_t kIoProductCode = 0x00001001;
inline constexpr std::uint32_t kDeviceTypeCsp = 0x00020192;
inline constexpr char kDriveDeviceName[] = "inkcell CSP drive";
/// Default process data sync managers of a drive (SM2 outputs, SM3 inputs).
inline constexpr std::uint16_t kDriveOutputAddress = 0x1100;
inline constexpr std::uint16_t kDriveInputAddress = 0x1180;

/// The drive's ESI content (SII image source): CoE with SDO info and configurable PDOs, mailbox
/// 0x1000/0x1080 × 128, SM2 0x1100 (6 bytes), SM3 0x1180 (10 bytes), DC modes "DC SYNC0"
/// (AssignActivate 0x0300) and "Free run".
DeviceDescription DriveDescription(int position);

class DriveSlave : public EmulatedEsc {
 public:
  /// The drive at 0-based chain `position` (axis position+1) configured from `options`.
  DriveSlave(int position, const SimOptions& options);
  /// The same with another device description (a drive profile): its identity, mailbox and
  /// process data sync managers, its first RxPDO/TxPDO as the default mapping (read-only, as
  /// are the assignments, when the PDOs are fixed), 0x60F4 only when those inputs map it.
  DriveSlave(int position, const SimOptions& options, const DeviceDescription& description);

  void Cycle() override;

  Cia402Drive& model() { return model_; }
  ObjectDictionary& od() { return od_; }
  SdoServer& sdo() { return sdo_; }
  /// Process data sizes of the current mapping, bytes.
  std::size_t RxBytes() const;
  std::size_t TxBytes() const;
  /// Largest |following error actual| seen in Operation enabled, counts.
  std::int32_t max_following_error() const { return max_fe_; }
  /// SYNC0 cycle time used for the model, ns.
  std::int64_t CycleNs() const;

 protected:
  std::uint16_t CheckTransition(ethercat::AlState from, ethercat::AlState to) override;
  void OnStateChanged(ethercat::AlState from, ethercat::AlState to) override;
  void OnMailbox(std::span<const std::uint8_t> message) override;

 private:
  struct Mapped {
    OdEntry* entry;
    std::size_t offset;
    std::size_t bytes;
  };
  void BuildDictionary(const SimOptions& options, const DeviceDescription& description);
  void DescribeObjects();  // names and object codes for the SDO Information service
  void AnswerSdoInfo(std::span<const std::uint8_t> request);
  /// Bytes mapped by assignment object `assign` (0x1C12/0x1C13); false when the assignment
  /// names a PDO the drive does not have. Fills `out` when given.
  bool Mapping(std::uint16_t assign, std::vector<Mapped>* out, std::size_t& bytes);
  void PackInputs();
  void SyncObjects();
  void PostMailboxError(std::uint16_t detail);

  int position_;
  std::int64_t default_cycle_ns_;
  std::uint8_t sync_activation_ = 0x03;  // 0x0981 bits SYNC0 needs (AssignActivate >> 8)
  ObjectDictionary od_;
  SdoServer sdo_;
  Cia402Drive model_;
  std::vector<Mapped> rx_map_;
  std::vector<Mapped> tx_map_;
  std::uint8_t last_counter_ = 0;
  std::uint8_t reply_counter_ = 0;
  std::vector<std::uint8_t> last_request_;
  std::vector<std::uint8_t> last_reply_;
  std::vector<std::uint8_t> scratch_;
  std::int32_t max_fe_ = 0;
};

}  // namespace inkcell::ecat_sim
