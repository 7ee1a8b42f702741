// The simulated digital I/O slave that carries the ink valve: no mailbox, one output byte in
// SM2 at 0x1000 (bit 0 = ink valve) and one input byte in SM3 at 0x1080 (bit 0 = e-stop
// pressed; bit 1 = echo of the valve output actually applied). The valve follows the output
// only in OP with valid outputs; leaving OP (request, watchdog, injected fault) turns it off.
// Counts valve on-transitions and valve-on cycles, so tests can assert "valve off" and
// "no ink twice".
//
//   IoSlave io(/*position=*/7);
//   io.SetEstop(true);
#pragma once

#include <cstdint>

#include "sim/ecat/esc.h"

namespace inkcell::ecat_sim {

/// I/O slave process image.
inline constexpr std::uint16_t kIoOutputAddress = 0x1000;
inline constexpr std::uint16_t kIoInputAddress = 0x1080;
inline constexpr std::uint8_t kIoValveBit = 0x01;      ///< output bit 0
inline constexpr std::uint8_t kIoEstopBit = 0x01;      ///< input bit 0 (1 = pressed)
inline constexpr std::uint8_t kIoValveEchoBit = 0x02;  ///< input bit 1

/// The I/O slave's ESI content: no mailbox, no DC, SM0/SM1 unused, SM2 0x1000 and SM3 0x1080
/// of one byte each with fixed PDOs 0x1600 (valve bit) and 0x1A00 (e-stop, valve echo).
DeviceDescription IoDescription(int position);

class IoSlave : public EmulatedEsc {
 public:
  explicit IoSlave(int position);
  /// An I/O device of another description (profile): its process data SMs are the ones of
  /// type outputs/inputs there, one byte each.
  explicit IoSlave(const DeviceDescription& description);

  void Cycle() override;

  void SetEstop(bool pressed);
  bool estop() const { return estop_; }
  bool valve_on() const { return valve_; }
  std::int64_t valve_on_transitions() const { return on_transitions_; }
  std::int64_t valve_on_cycles() const { return on_cycles_; }

 protected:
  std::uint16_t CheckTransition(ethercat::AlState from, ethercat::AlState to) override;
  void OnStateChanged(ethercat::AlState from, ethercat::AlState to) override;

 private:
  void SetValve(bool on);
  void PackInputs();

  struct ProcessSm {
    int sm = 0;
    std::uint16_t address = 0;
  };
  ProcessSm out_{2, kIoOutputAddress};
  ProcessSm in_{3, kIoInputAddress};
  bool estop_ = false;
  bool valve_ = false;
  std::int64_t on_transitions_ = 0;
  std::int64_t on_cycles_ = 0;
};

}  // namespace inkcell::ecat_sim
