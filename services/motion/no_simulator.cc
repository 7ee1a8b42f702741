// The production inkcell-motiond's answer to motion_exec::DaemonSimulator(): no simulator is
// linked, so --bus sim is refused. inkcell-motiond-sim (sim/ecat) is the same daemon with the
// slave simulator, for simulated cells.
#include "services/motion/execution/execution_bus.h"

namespace inkcell::motion_exec {

const Simulator* DaemonSimulator() { return nullptr; }

}  // namespace inkcell::motion_exec
