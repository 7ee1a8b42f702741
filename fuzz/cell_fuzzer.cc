// Fuzzes the cell JSON reader (services/motion/core/cell.h CellFromJson).
#include <cstddef>
#include <cstdint>

#include "services/motion/core/cell.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  (void)inkcell::motion::CellFromJson(absl::string_view(reinterpret_cast<const char*>(data), size));
  return 0;
}
