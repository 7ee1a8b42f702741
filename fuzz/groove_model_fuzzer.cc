// Fuzzes the inspection's groove-model and camera-model JSON readers
// (services/inspection/core/groove_model.h ParseGrooveModel, ParseCameraModel): files a cell
// hands to `inkcell inspect --grooves --camera`; ParseCameraCalibration, the station camera file
// of inkcell-inspectd --camera-calibration.
#include <cstddef>
#include <cstdint>

#include "services/inspection/core/groove_model.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const absl::string_view text(reinterpret_cast<const char*>(data), size);
  (void)inkcell::inspection::ParseGrooveModel(text);
  (void)inkcell::inspection::ParseCameraModel(text);
  (void)inkcell::inspection::ParseCameraCalibration(text);
  return 0;
}
