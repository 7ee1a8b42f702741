// Training and held-out data for the inspection segmenter (tools/train/train_segmenter.py):
// domain-randomised views of the simulator's ball (looks.h) seen through the window the
// inspection gives the network (onnx_window.h, BallWindow), with the true groove and ink
// masks' area fractions as targets. Written as two NumPy arrays (.npy, uint8):
//   PREFIX.x.npy  N × 3 × P × P   the window's RGB, 0..255
//   PREFIX.y.npy  N × 2 × P × P   groove and ink fractions, 0..255 (the physical groove edge)
//
//   DatasetOptions o;  o.count = 800;  o.first_seed = 1;
//   absl::Status s = WriteSegmenterDataset("/tmp/train", o);
//
// Sample i depends only on first_seed + i (a held-out set uses another seed range).
#pragma once

#include <cstdint>
#include <string>

#include "absl/status/status.h"

namespace inkcell::render {

/// The generator's version: bump when the looks or the sampling change (the model's card
/// records which data it was trained on). 2: the motion streak is the blur's length (1 rounded
/// the streak's ends to whole pixels); nothing else differs from 1.
inline constexpr int kSegmenterDataVersion = 2;

struct DatasetOptions {
  int count = 100;               ///< samples
  std::uint64_t first_seed = 1;  ///< sample i uses first_seed + i
  int pixels = 256;              ///< the window's side for the network
  absl::Status Validate() const;
};

/// Writes PREFIX.x.npy and PREFIX.y.npy (atomically: nothing is left on error).
absl::Status WriteSegmenterDataset(const std::string& prefix, const DatasetOptions& options);

}  // namespace inkcell::render
