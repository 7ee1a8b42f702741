// Process-wide allocator tuning for programs that process large clouds.
//
// Two costs show up with 500 k-point scans, both from fresh memory being faulted in page by page
// (on virtual machines a page fault costs microseconds, i.e. tens of ms per scan):
//  * glibc hands large freed blocks back to the kernel and faults them in again on the next scan;
//    KeepFreedMemoryInProcess() keeps them in the process.
//  * every first touch of a 4 KiB page faults; glibc ≥ 2.35 backs its heap with transparent huge
//    pages when started with GLIBC_TUNABLES=glibc.malloc.hugetlb=1, which can only be set before
//    the process starts: ReexecWithHugePageHeap() re-executes the program once with it.
//
//   int main(int argc, char** argv) {
//     inkcell::ReexecWithHugePageHeap(argv);   // returns only when no re-exec happened
//     inkcell::KeepFreedMemoryInProcess();
//     ...
//   }
#pragma once

namespace inkcell {

/// Raises glibc's mmap and trim thresholds (32 MiB, its maximum, / 1 GiB) so freed buffers are
/// reused by the process instead of being unmapped. No effect on other C libraries.
void KeepFreedMemoryInProcess();

/// Re-executes /proc/self/exe with glibc.malloc.hugetlb=1 added to GLIBC_TUNABLES, unless it is
/// already there or INKCELL_NO_REEXEC is set. Returns (doing nothing) when the re-exec is not
/// possible; never fails.
void ReexecWithHugePageHeap(char** argv);

}  // namespace inkcell
