#include "common/allocator_tuning.h"

#include <cstdlib>  // defines __GLIBC__ (through <features.h>) for the checks below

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

void ReturnLargeFreedBlocksToSystem() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, 256 << 10);  // setting it stops glibc from raising both thresholds
  mallopt(M_TRIM_THRESHOLD, 1 << 20);
  malloc_trim(0);
#endif
}

}  // namespace inkcell
