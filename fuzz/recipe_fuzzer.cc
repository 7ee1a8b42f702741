// Fuzzes the recipe JSON reader (common/recipe.h RecipeFromJson).
#include <cstddef>
#include <cstdint>

#include "common/recipe.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  (void)inkcell::RecipeFromJson(absl::string_view(reinterpret_cast<const char*>(data), size));
  return 0;
}
