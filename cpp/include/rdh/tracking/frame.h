// A frame being tracked: its features, its pose estimate and the map point matched to each
// keypoint (with an outlier flag from pose optimisation).
#pragma once

#include "rdh/map/features.h"
#include "rdh/map/map.h"
#include "rdh/optim/pose_optimizer.h"

#include <vector>

namespace rdh::tracking {

/// One tracked frame.
struct Frame {
  long index = 0;
  double timestamp = 0.0;
  map::FrameFeatures features;
  map::Isometry cam_from_world = map::Isometry::Identity();
  std::vector<map::Id> points;
  std::vector<bool> outlier;
  /// The last optimise_pose had too few verified matches and used the unverified ones too.
  bool pose_from_unverified = false;
  /// The thermal mask found a person somewhere in this frame.
  bool person_in_view = false;
  /// Set by the tracker while the map is younger than the verification window and the thermal
  /// mask has found nobody since it began: no point outside the thermal view can have been
  /// verified yet, so the verified points are only those of that narrow view, and the agreeing
  /// unverified ones refine the pose without the chi-square bound.
  bool verified_view_only = false;

  /// Map points matched and not flagged outliers.
  int matched_inliers() const;
  /// Forget all matches.
  void clear_matches();
  /// Optimise `cam_from_world` against the matched points (Ceres, Huber, chi-square rounds):
  /// matches whose point has left the map are dropped, each other match's `outlier` flag is
  /// set from the result. Matches of unverified points (map.h) do not enter this optimisation;
  /// their flag says whether they reproject within the chi-square bound at the optimised pose,
  /// and those that do then join the verified inliers in a second solve, whose pose is kept
  /// only when the verified points can hardly tell it from their own (refine_with_agreeing).
  /// Their flags stay those of the verified pose, so no point confirms itself.
  /// With fewer than kMinVerifiedMatches verified matches (a turn into a part of the scene the
  /// thermal camera has not seen) the unverified ones are used from the start, as without the
  /// check. Returns the inliers among the matches used (0, pose unchanged, with fewer than 3).
  int optimise_pose(const map::Map& map, const map::FeatureCamera& camera);

 private:
  /// Keep the pose of the verified inliers and the agreeing unverified matches together when the
  /// verified inliers' chi-square rises from their own optimum by no more than a pose's 95 %
  /// bound (6 degrees of freedom), measured in their own residual scale; always while
  /// `verified_view_only`.
  void refine_with_agreeing(const std::vector<optim::PoseObservation>& verified,
                            const std::vector<std::size_t>& verified_index,
                            const optim::PoseOptimResult& verified_result,
                            const std::vector<optim::PoseObservation>& agreeing,
                            const map::FeatureCamera& camera);
  /// Matches among `matches` (keypoint indices) not flagged outliers.
  int inliers_among(const std::vector<std::size_t>& matches) const;
};

}  // namespace rdh::tracking
