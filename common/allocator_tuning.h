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
// The opposite need: a daemon whose every request allocates and frees a large working set on a
// thread of its own (the motion service: a ball's trajectory, its feedback and the feedback CSV,
// 10-30 MB). glibc gives threads arenas of their own (up to 8 per core), and once a large block
// has been freed it serves blocks up to that size from the arenas and trims an arena's top only
// when twice that much is free there: each arena a request lands in keeps a working set resident
// (locked, under mlockall) for good, and the resident size grows for as long as requests land in
// new ones. ReturnLargeFreedBlocksToSystem() fixes both thresholds low instead.
//
//   int main(int argc, char** argv) {
//     inkcell::KeepFreedMemoryInProcess();
//     ...
//   }
//   // or, in a daemon of the second kind, before it serves:
//   inkcell::ReturnLargeFreedBlocksToSystem();
#pragma once

namespace inkcell {

/// Raises glibc's mmap and trim thresholds (32 MiB, its maximum, / 1 GiB) so freed buffers are
/// reused by the process instead of being unmapped. No effect on other C libraries.
void KeepFreedMemoryInProcess();

/// Fixes glibc's mmap threshold at 256 KiB and its trim threshold at 1 MiB (instead of letting
/// them rise to the largest block freed so far): a block of 256 KiB or more is mapped on its own
/// and unmapped when freed, and an arena gives back a free top of 1 MiB or more. Then malloc_trim
/// gives back the free pages inside the arenas. Costs a page fault per 4 KiB of each large block
/// (the blocks are fresh every time). No effect on other C libraries.
void ReturnLargeFreedBlocksToSystem();

}  // namespace inkcell
