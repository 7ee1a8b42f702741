#include "common/allocator_tuning.h"

#include <unistd.h>

#include <cstdlib>  // defines __GLIBC__ (through <features.h>) for the checks below
#include <cstring>
#include <string>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace inkcell {

void KeepFreedMemoryInProcess() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc refuses more than 32 MiB on 64-bit
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
}

void ReexecWithHugePageHeap(char** argv) {
#if defined(__GLIBC__) && defined(__linux__)
  if (std::getenv("INKCELL_NO_REEXEC") != nullptr) return;
  const char* current = std::getenv("GLIBC_TUNABLES");
  if (current != nullptr && std::strstr(current, "glibc.malloc.hugetlb") != nullptr) return;
  std::string tunables = "glibc.malloc.hugetlb=1";
  if (current != nullptr && *current != '\0') tunables = std::string(current) + ":" + tunables;
  if (::setenv("GLIBC_TUNABLES", tunables.c_str(), 1) != 0) return;
  ::execv("/proc/self/exe", argv);
  // Not reached unless execv failed: go on with the ordinary heap.
  ::unsetenv("GLIBC_TUNABLES");
  if (current != nullptr) ::setenv("GLIBC_TUNABLES", current, 1);
#else
  (void)argv;
#endif
}

}  // namespace inkcell
