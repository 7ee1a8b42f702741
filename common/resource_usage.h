// Resource figures a program reports about itself.
#pragma once

#include <sys/resource.h>

namespace inkcell {

/// Peak resident set size of this process so far, MiB.
inline double PeakRssMb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;
}

}  // namespace inkcell
