// Bridge adapter of local mapping's building blocks, for tests: triangulation of new points
// between two keyframes given as keypoints, descriptors, depth and pose.
#pragma once

#include "rust/cxx.h"

namespace rdh::ffi {

struct SlamSettings;
struct TriangulationView;
struct TriangulationOutcome;

/// Two keyframes in an empty map, then rdh::mapping::triangulate_pair from `a` to `b`.
/// Throws std::invalid_argument for bad settings, a keypoint level outside the pyramid, or
/// descriptor / depth buffers that do not match the keypoint count.
TriangulationOutcome triangulate_keyframe_pair(const SlamSettings& settings,
                                               const TriangulationView& a,
                                               const TriangulationView& b);

}  // namespace rdh::ffi
