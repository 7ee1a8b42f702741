// Fuzzes the point-cloud readers (common/cloud_io.h ParsePointCloud): PLY (ascii and binary),
// PCD (ascii, binary, binary_compressed) and XYZ text, each format forced and detected.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "common/cloud_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const absl::string_view bytes(reinterpret_cast<const char*>(data), size);
  for (inkcell::CloudFormat f : {inkcell::CloudFormat::kAuto, inkcell::CloudFormat::kPly,
                                 inkcell::CloudFormat::kPcd, inkcell::CloudFormat::kXyz}) {
    for (inkcell::NonFinitePolicy nf :
         {inkcell::NonFinitePolicy::kReject, inkcell::NonFinitePolicy::kDrop}) {
      inkcell::CloudReadOptions o;
      o.format = f;
      o.non_finite = nf;
      o.max_points = 100'000;  // the limit itself is under test, not the machine's memory
      inkcell::CloudReadReport report;
      absl::StatusOr<inkcell::PointCloud> cloud =
          inkcell::ParsePointCloud(bytes, o, "fuzz", &report);
      // A cloud that was accepted respects the limit it was read under.
      if (cloud.ok() && (cloud->size() > o.max_points || cloud->size() != report.points)) {
        std::abort();
      }
    }
  }
  return 0;
}
