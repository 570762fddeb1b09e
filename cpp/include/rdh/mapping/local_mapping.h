// Local mapping (paper §3.1; ORB-SLAM2's LocalMapping design, our code), run on each new
// keyframe: insert it (observations of the points tracking matched, covisibility edges),
// cull recent points that tracking rarely finds, fuse duplicated points with the neighbours,
// local bundle adjustment (Ceres: the keyframe and its covisible keyframes and their points
// move, keyframes that only see those points are fixed), and cull keyframes whose points are
// seen by at least three other keyframes. New points come from depth, made by the tracker when
// it creates the keyframe (RGB-D: every close keypoint), and from the keyframe's other keypoints
// matched in its neighbours (rdh/mapping/triangulation.h).
#pragma once

#include "rdh/map/map.h"
#include "rdh/slam/settings.h"

#include <vector>

namespace rdh::mapping {

/// Counters of what local mapping did, for run.json.
struct MappingStats {
  long keyframes_processed = 0;
  long points_culled = 0;
  long points_fused = 0;
  /// New points from keypoints matched in a neighbour: triangulated, or placed by the depth of
  /// the keypoint whose depth gives more parallax than the two rays.
  long points_triangulated = 0;
  long points_from_matched_depth = 0;
  long keyframes_culled = 0;
  long bundle_adjustments = 0;
  long bundle_adjustment_failures = 0;
  long ba_outliers_removed = 0;
  double ms_bundle_adjustment = 0.0;
};

/// Local mapping over a map it shares with the tracker (synchronous calls).
class LocalMapping {
 public:
  LocalMapping(const slam::SlamSettings& settings, map::Map& map);

  /// Run every stage for a new keyframe.
  void process(map::Id keyframe);

  const MappingStats& stats() const { return stats_; }

 private:
  void insert_keyframe(map::Id keyframe);
  void cull_recent_points(map::Id keyframe);
  void create_points_by_matching(map::Id keyframe);
  void fuse_with_neighbours(map::Id keyframe);
  void local_bundle_adjustment(map::Id keyframe);
  void cull_keyframes(map::Id keyframe);

  slam::SlamSettings settings_;
  map::Map& map_;
  std::vector<map::Id> recent_points_;
  MappingStats stats_;
};

}  // namespace rdh::mapping
