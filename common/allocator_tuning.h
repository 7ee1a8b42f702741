// Process-wide allocator tuning for programs that process large clouds and images.
//
// Two costs show up with 500 k-point scans, both from fresh memory being faulted in page by page
// (on virtual machines a page fault costs microseconds, i.e. tens of ms per scan):
//  * glibc hands large freed blocks back to the kernel and faults them in again on the next scan;
//    KeepFreedMemoryInProcess() keeps them in the process, so a daemon faults its working set in
//    once, on its first request.
//  * every first touch of a 4 KiB page faults; glibc >= 2.35 backs its heap with transparent huge
//    pages when the process starts with GLIBC_TUNABLES=glibc.malloc.hugetlb=1. That can only be
//    set before a process starts, so the launcher sets it: the `inkcell` front end for the
//    command it executes (tools/inkcell/main.cc), the images' environment for the daemons
//    (docker/Dockerfile). No program re-executes itself for it.
//
//   int main(int argc, char** argv) {
//     inkcell::KeepFreedMemoryInProcess();
//     ...
//   }
#pragma once

namespace inkcell {

/// Raises glibc's mmap and trim thresholds (32 MiB, its maximum, / 1 GiB) so freed buffers are
/// reused by the process instead of being unmapped. No effect on other C libraries.
void KeepFreedMemoryInProcess();

}  // namespace inkcell
