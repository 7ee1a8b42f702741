// Fuzzes the traj.csv reader (services/motion/core/trajectory.h ParseTrajectoryCsv).
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "services/motion/core/trajectory.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  inkcell::motion::TrajectoryReadOptions o;
  o.max_rows = 10'000;
  absl::StatusOr<inkcell::motion::Trajectory> t = inkcell::motion::ParseTrajectoryCsv(
      absl::string_view(reinterpret_cast<const char*>(data), size), o, "fuzz.csv");
  if (t.ok() && (t->samples.empty() || t->samples.size() > o.max_rows)) std::abort();
  return 0;
}
