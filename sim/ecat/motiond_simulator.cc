// inkcell-motiond-sim's answer to motion_exec::DaemonSimulator(): the in-process slave simulator
// behind --bus sim. Linked only into that binary; the production inkcell-motiond links
// services/motion/no_simulator.cc instead.
#include "services/motion/execution/execution_bus.h"
#include "sim/ecat/execution_simulator.h"

namespace inkcell::motion_exec {

const Simulator* DaemonSimulator() { return &ecat_sim::ExecutionSimulator(); }

}  // namespace inkcell::motion_exec
