// Process-wide allocator tuning for programs that process large clouds repeatedly.
//
// glibc returns large freed blocks to the kernel (mmap/trim) and takes them back on the next
// allocation, so every scan pays page faults for its buffers again; on virtual machines a fault
// can cost microseconds per 4 KiB page, i.e. tens of ms per scan. Call once at the start of main.
//
//   int main() { inkcell::KeepFreedMemoryInProcess(); ... }
#pragma once

namespace inkcell {

/// Raises glibc's mmap and trim thresholds (32 MiB, its maximum, / 1 GiB) so freed buffers are reused by the
/// process instead of being unmapped. No effect on other C libraries.
void KeepFreedMemoryInProcess();

}  // namespace inkcell
