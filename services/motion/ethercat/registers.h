// EtherCAT constants shared by the master and the slave simulator: command codes, ESC register
// addresses, AL states and codes, SII word addresses, mailbox and CoE types, CiA 402 objects.
// Values follow the ETG.1000 wire format as decoded by Wireshark's EtherCAT dissector; see
// ethercat-notes.md in the shared reference folder for citations.
//
//   Datagram d;  d.command = Command::kFprd;  d.SetPhysical(0x1001, reg::kAlStatus);
#pragma once

#include <cstddef>
#include <cstdint>

namespace inkcell::ethercat {

/// EtherType of EtherCAT frames.
inline constexpr std::uint16_t kEtherType = 0x88A4;
/// Smallest Ethernet frame without FCS (shorter frames are padded), bytes.
inline constexpr std::size_t kMinFrameBytes = 60;
/// Largest Ethernet frame without FCS, bytes.
inline constexpr std::size_t kMaxFrameBytes = 1514;
/// Ethernet header (destination, source, EtherType), bytes.
inline constexpr std::size_t kEthernetHeaderBytes = 14;
/// EtherCAT header (length + type), bytes.
inline constexpr std::size_t kEcatHeaderBytes = 2;
/// Datagram header (cmd, idx, address, len, irq) and trailing working counter, bytes.
inline constexpr std::size_t kDatagramHeaderBytes = 10;
inline constexpr std::size_t kWkcBytes = 2;
/// Largest datagram payload in one frame, bytes.
inline constexpr std::size_t kMaxDatagramData =
    kMaxFrameBytes - kEthernetHeaderBytes - kEcatHeaderBytes - kDatagramHeaderBytes - kWkcBytes;

/// Datagram command codes.
enum class Command : std::uint8_t {
  kNop = 0,
  kAprd = 1,
  kApwr = 2,
  kAprw = 3,
  kFprd = 4,
  kFpwr = 5,
  kFprw = 6,
  kBrd = 7,
  kBwr = 8,
  kBrw = 9,
  kLrd = 10,
  kLwr = 11,
  kLrw = 12,
  kArmw = 13,
  kFrmw = 14,
};
/// Short name ("APRD", "LRW", ...); "UNKNOWN" for codes beyond 14.
const char* CommandName(Command c);

/// ESC register addresses (physical memory of a slave).
namespace reg {
inline constexpr std::uint16_t kType = 0x0000;             ///< u8 type, u8 revision, u16 build
inline constexpr std::uint16_t kFmmuCount = 0x0004;        ///< u8
inline constexpr std::uint16_t kSmCount = 0x0005;          ///< u8
inline constexpr std::uint16_t kFeatures = 0x0008;         ///< u16; bit 2 = DC supported
inline constexpr std::uint16_t kStationAddress = 0x0010;   ///< u16 configured station address
inline constexpr std::uint16_t kDlStatus = 0x0110;         ///< u16
inline constexpr std::uint16_t kAlControl = 0x0120;        ///< u16: state bits 0–3, bit 4 ack
inline constexpr std::uint16_t kAlStatus = 0x0130;         ///< u16: state bits 0–3, bit 4 error
inline constexpr std::uint16_t kAlStatusCode = 0x0134;     ///< u16
inline constexpr std::uint16_t kWatchdogDivider = 0x0400;  ///< u16
inline constexpr std::uint16_t kWatchdogProcessData = 0x0420;  ///< u16, 0 disables
/// 0x0400 value for 100 µs watchdog steps: (2498 + 2) × 40 ns.
inline constexpr std::uint16_t kWatchdogDivider100us = 2498;
inline constexpr std::uint16_t kSiiConfig = 0x0500;   ///< u8: 0 = EEPROM owned by the master
inline constexpr std::uint16_t kSiiControl = 0x0502;  ///< u16: 0x0100 read, bit 15 busy
inline constexpr std::uint16_t kSiiAddress = 0x0504;  ///< u32 word address
inline constexpr std::uint16_t kSiiData = 0x0508;     ///< 4 or 8 bytes read data
inline constexpr std::uint16_t kFmmu0 = 0x0600;       ///< 16 bytes per FMMU
inline constexpr std::uint16_t kFmmuSize = 16;
inline constexpr std::uint16_t kSm0 = 0x0800;  ///< 8 bytes per sync manager
inline constexpr std::uint16_t kSmSize = 8;
inline constexpr std::uint16_t kDcReceiveTime = 0x0900;       ///< u32 × 4 ports, latch on write
inline constexpr std::uint16_t kDcSystemTime = 0x0910;        ///< u64 ns
inline constexpr std::uint16_t kDcSystemTimeOffset = 0x0920;  ///< u64 ns
inline constexpr std::uint16_t kDcSystemTimeDelay = 0x0928;   ///< u32 ns
/// u32 sign-magnitude: bit 31 set when the local copy is smaller than the received time,
/// bits 30..0 the mean difference (filter depth 0x0934), ns.
inline constexpr std::uint16_t kDcSystemTimeDifference = 0x092C;
inline constexpr std::uint16_t kDcSpeedCounterStart = 0x0930;  ///< u16; a write resets 0x0932
inline constexpr std::uint16_t kDcSpeedCounterDiff = 0x0932;   ///< i16, the learnt drift
inline constexpr std::uint16_t kDcTimeFilterDepth = 0x0934;    ///< u8 (bits 3..0)
inline constexpr std::uint16_t kDcSpeedFilterDepth = 0x0935;   ///< u8 (bits 3..0)
inline constexpr std::uint16_t kDcCyclicUnitControl = 0x0980;  ///< u8
inline constexpr std::uint16_t kDcActivation = 0x0981;         ///< u8: bit 0 cyclic op, bit 1 SYNC0
inline constexpr std::uint16_t kDcStartTime = 0x0990;          ///< u64 ns
inline constexpr std::uint16_t kDcSync0Cycle = 0x09A0;         ///< u32 ns
inline constexpr std::uint16_t kDcSync1Cycle = 0x09A4;         ///< u32 ns
/// Offset of SM n's register block.
constexpr std::uint16_t Sm(int n) { return static_cast<std::uint16_t>(kSm0 + kSmSize * n); }
/// Offset of FMMU n's register block.
constexpr std::uint16_t Fmmu(int n) { return static_cast<std::uint16_t>(kFmmu0 + kFmmuSize * n); }
/// Byte of an SM block: status (bit 3 = mailbox full).
inline constexpr std::uint16_t kSmStatusByte = 5;
}  // namespace reg

/// SM control byte: mode bits 1:0 (0 buffered, 2 mailbox), direction bits 3:2 (0 read by the
/// master, 1 written by the master), bit 5 PDI interrupt, bit 6 watchdog.
namespace sm {
inline constexpr std::uint8_t kMailboxOut = 0x26;  ///< SM0: master → slave mailbox
inline constexpr std::uint8_t kMailboxIn = 0x22;   ///< SM1: slave → master mailbox
inline constexpr std::uint8_t kOutputs = 0x64;     ///< SM2: process data outputs, watchdog on
inline constexpr std::uint8_t kInputs = 0x20;      ///< SM3: process data inputs
inline constexpr std::uint8_t kWatchdog = 0x40;    ///< control bit 6: SM watchdog enabled
inline constexpr std::uint8_t kStatusMailboxFull = 0x08;
}  // namespace sm

/// AL states (bits 0–3 of AL control/status).
enum class AlState : std::uint8_t {
  kNone = 0,
  kInit = 1,
  kPreOp = 2,
  kBoot = 3,
  kSafeOp = 4,
  kOp = 8,
};
/// "INIT", "PRE-OP", "BOOT", "SAFE-OP", "OP" or "UNKNOWN(n)"-style text.
const char* AlStateName(AlState s);
inline constexpr std::uint16_t kAlErrorBit = 0x0010;  ///< AL status error flag / control ack

/// AL status codes (register 0x0134).
namespace al_code {
inline constexpr std::uint16_t kNoError = 0x0000;
inline constexpr std::uint16_t kInvalidStateChange = 0x0011;
inline constexpr std::uint16_t kUnknownState = 0x0012;
inline constexpr std::uint16_t kInvalidMailboxConfig = 0x0016;
inline constexpr std::uint16_t kSmWatchdog = 0x001B;
inline constexpr std::uint16_t kInvalidOutputConfig = 0x001D;
inline constexpr std::uint16_t kInvalidInputConfig = 0x001E;
inline constexpr std::uint16_t kInvalidDcSync = 0x0030;
}  // namespace al_code
/// Human-readable AL status code ("SM watchdog", ...), "unknown AL status code" otherwise.
const char* AlCodeText(std::uint16_t code);

/// SII (EEPROM) word addresses.
namespace sii {
inline constexpr std::uint16_t kVendorId = 0x0008;          ///< u32
inline constexpr std::uint16_t kProductCode = 0x000A;       ///< u32
inline constexpr std::uint16_t kRevision = 0x000C;          ///< u32
inline constexpr std::uint16_t kSerial = 0x000E;            ///< u32
inline constexpr std::uint16_t kRxMailboxOffset = 0x0018;   ///< u16 (SM0 start)
inline constexpr std::uint16_t kRxMailboxSize = 0x0019;     ///< u16
inline constexpr std::uint16_t kTxMailboxOffset = 0x001A;   ///< u16 (SM1 start)
inline constexpr std::uint16_t kTxMailboxSize = 0x001B;     ///< u16
inline constexpr std::uint16_t kMailboxProtocols = 0x001C;  ///< u16; bit 2 = CoE
inline constexpr std::uint16_t kCategories = 0x0040;        ///< first category header
inline constexpr std::uint16_t kControlRead = 0x0100;       ///< SII control: read command
inline constexpr std::uint16_t kControlBusy = 0x8000;       ///< SII control: busy
inline constexpr std::uint16_t kProtocolCoe = 0x0004;
}  // namespace sii

/// Mailbox types (low nibble of the mailbox header's type byte).
namespace mbx {
inline constexpr std::uint8_t kTypeError = 0x00;
inline constexpr std::uint8_t kTypeCoe = 0x03;
inline constexpr std::size_t kHeaderBytes = 6;  ///< len u16, address u16, channel/prio u8, type u8
}  // namespace mbx

/// CoE service (bits 12–15 of the CoE header).
namespace coe {
inline constexpr std::uint8_t kEmergency = 1;
inline constexpr std::uint8_t kSdoRequest = 2;
inline constexpr std::uint8_t kSdoResponse = 3;
inline constexpr std::size_t kHeaderBytes = 2;
}  // namespace coe

/// CiA 402 and communication objects used by the cell.
namespace obj {
inline constexpr std::uint16_t kDeviceType = 0x1000;
inline constexpr std::uint16_t kRxPdoMap = 0x1600;  ///< first RxPDO (outputs) mapping
inline constexpr std::uint16_t kTxPdoMap = 0x1A00;  ///< first TxPDO (inputs) mapping
inline constexpr std::uint16_t kSmComType = 0x1C00;
inline constexpr std::uint16_t kRxPdoAssign = 0x1C12;  ///< SM2 PDO assignment
inline constexpr std::uint16_t kTxPdoAssign = 0x1C13;  ///< SM3 PDO assignment
inline constexpr std::uint16_t kSyncOutput = 0x1C32;   ///< :01 sync mode (2 = SYNC0)
inline constexpr std::uint16_t kErrorCode = 0x603F;
inline constexpr std::uint16_t kControlword = 0x6040;
inline constexpr std::uint16_t kStatusword = 0x6041;
inline constexpr std::uint16_t kQuickStopOption = 0x605A;
inline constexpr std::uint16_t kModesOfOperation = 0x6060;
inline constexpr std::uint16_t kModesDisplay = 0x6061;
inline constexpr std::uint16_t kPositionActual = 0x6064;
inline constexpr std::uint16_t kFollowingErrorWindow = 0x6065;
inline constexpr std::uint16_t kFollowingErrorTimeout = 0x6066;
inline constexpr std::uint16_t kTargetPosition = 0x607A;
inline constexpr std::uint16_t kSoftwareLimits = 0x607D;
inline constexpr std::uint16_t kMaxProfileVelocity = 0x607F;
inline constexpr std::uint16_t kFollowingErrorActual = 0x60F4;
inline constexpr std::uint16_t kInterpolationPeriod = 0x60C2;
inline constexpr std::uint16_t kDigitalInputs = 0x60FD;
inline constexpr std::uint16_t kDigitalOutputs = 0x60FE;  ///< :01 physical outputs
inline constexpr std::int8_t kModeCsp = 8;
}  // namespace obj

}  // namespace inkcell::ethercat
