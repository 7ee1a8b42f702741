// Fuzzes the plan.json reader (services/planning/core/plan_artifact.h ReadPlanArtifact). It takes a
// path, so each input is written to an in-memory file (memfd) first and read back through its
// /proc/self/fd path: no file system traffic, nothing left behind.
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "services/planning/core/plan_artifact.h"

namespace {

int PlanFd() {
  static const int fd = [] {
    const int f = ::memfd_create("plan.json", MFD_CLOEXEC);
    if (f < 0) std::abort();
    return f;
  }();
  return fd;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const int fd = PlanFd();
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, data, size, 0) != static_cast<ssize_t>(size)) {
    std::abort();
  }
  const std::string path = "/proc/self/fd/" + std::to_string(fd);
  for (bool allow_incomplete : {false, true}) {
    inkcell::planning::ReadPlanOptions o;
    o.allow_incomplete = allow_incomplete;
    (void)inkcell::planning::ReadPlanArtifact(path, o);
  }
  return 0;
}
