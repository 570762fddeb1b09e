// ORB features (Rublee et al. 2011, as configured by ORB-SLAM2): the settings, one keypoint, and
// an extraction result. Keypoint coordinates are in pixels of the full-resolution (level 0)
// image; `angle` is the intensity-centroid orientation in radians, [0, 2*pi); descriptors are
// 256-bit steered BRIEF strings stored as 32 bytes per keypoint, bit i in byte i / 8 at bit
// position i % 8 (least significant first).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace rdh::orb {

/// Bytes per descriptor (256 bits).
constexpr std::size_t kDescriptorBytes = 32;

/// Extractor settings, set from Rust's OrbSettings (src/slam/orb.rs), which holds the defaults.
struct OrbSettings {
  /// Total keypoint budget over all levels.
  int n_features = 0;
  /// Scale between consecutive pyramid levels (> 1).
  double scale_factor = 0.0;
  /// Pyramid levels (>= 1).
  int n_levels = 0;
  /// FAST threshold tried first in each cell.
  int ini_fast_threshold = 0;
  /// FAST threshold used in a cell where the first found nothing.
  int min_fast_threshold = 0;
  /// Edge of a FAST detection cell, pixels of the level image.
  int cell_size = 0;
};

/// One keypoint.
struct Keypoint {
  /// Column, level-0 pixels.
  float x = 0.0F;
  /// Row, level-0 pixels.
  float y = 0.0F;
  /// Pyramid level it was detected at.
  int level = 0;
  /// Orientation, radians in [0, 2*pi) (image axes: x right, y down).
  float angle = 0.0F;
  /// FAST score.
  float response = 0.0F;
  /// Diameter of the descriptor patch, level-0 pixels (31 * scale^level).
  float size = 0.0F;
};

/// Keypoints and their descriptors (`descriptors.size() == kDescriptorBytes * keypoints.size()`).
struct Features {
  std::vector<Keypoint> keypoints;
  std::vector<std::uint8_t> descriptors;
};

}  // namespace rdh::orb
