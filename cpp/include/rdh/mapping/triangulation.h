// New map points by triangulation (ORB-SLAM2's CreateNewMapPoints design, our code). A keyframe
// gets points from depth when the tracker makes it, but only for close keypoints: far ones and
// those without depth (beyond the sensor's range, dark or shiny surfaces) stay free. Local
// mapping matches the new keyframe's free keypoints with its covisible keyframes' free keypoints
// (same vocabulary node when both have bags of words, else all pairs; Hamming, ratio test,
// epipolar line, orientation consistency) and makes a point of each match: by linear
// triangulation when the two rays have more parallax than either keypoint's depth would give,
// else from the better depth. A point is kept only when it lies in front of both cameras,
// reprojects within the chi-square bound in both (with the virtual right coordinate where there
// is depth) and its distances agree with the two keypoints' pyramid levels.
#pragma once

#include "rdh/map/map.h"

#include <cstddef>
#include <utility>
#include <vector>

namespace rdh::mapping {

/// Tuning of the triangulation; the defaults are the system's.
struct TriangulationSettings {
  /// Covisible keyframes searched.
  std::size_t neighbours = 10;
  /// Largest Hamming distance of a match (of 256 bits).
  int max_distance = 50;
  /// Best distance below ratio x second best among the keypoints near the epipolar line.
  float ratio = 0.7F;
  bool check_orientation = true;
};

/// What one call did.
struct TriangulationResult {
  /// Keyframe pairs searched (pairs with too short a baseline are skipped).
  long pairs = 0;
  /// Matches that passed the descriptor, epipolar and orientation tests.
  long matches = 0;
  /// Points made: by linear triangulation, and from a keypoint's depth.
  long triangulated = 0;
  long from_depth = 0;
  /// Ids of the new points, and whether each was triangulated (else placed by a depth).
  std::vector<map::Id> created;
  std::vector<bool> created_by_triangulation;
};

/// Make points for the free keypoints of `keyframe` matched in its best covisible keyframes.
TriangulationResult triangulate_new_points(map::Map& map, map::Id keyframe,
                                           const TriangulationSettings& settings);

/// The same between `keyframe` and one other keyframe, adding to `result` (a pair whose
/// centres are closer than the virtual stereo baseline is skipped).
void triangulate_pair(map::Map& map, map::Id keyframe, map::Id other,
                      const TriangulationSettings& settings, TriangulationResult& result);

/// The matching step alone: free keypoint of `a` -> free keypoint of `b`, one to one, in
/// increasing index of `a`.
std::vector<std::pair<std::size_t, std::size_t>> match_for_triangulation(
    const map::Map& map, const map::KeyFrame& a, const map::KeyFrame& b,
    const TriangulationSettings& settings);

}  // namespace rdh::mapping
