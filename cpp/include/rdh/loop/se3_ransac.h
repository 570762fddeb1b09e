// The loop transform from 3D-3D matches (RGB-D: depth gives the scale, so SE(3), not Sim(3) as
// in monocular ORB-SLAM2). Each correspondence pairs a keypoint of the current keyframe, lifted
// into its camera with its depth, with a map point of the loop side in the world. RANSAC draws
// three correspondences, solves the rigid transform in closed form (Umeyama's method, Eigen's
// implementation, without scale), and counts the correspondences whose loop-side point
// reprojects into the current keyframe within the virtual-stereo chi-square (u, v, u_R; 3 dof,
// 7.815). The best hypothesis is re-estimated on all its inliers and the inliers counted again.
// The random draws come from a fixed seed, so a run is repeatable.
#pragma once

#include "rdh/map/se3.h"
#include "rdh/optim/reprojection.h"

#include <Eigen/Core>

#include <cstdint>
#include <vector>

namespace rdh::loop {

/// One 3D-3D match.
struct Correspondence3d {
  /// The current keyframe's keypoint in its camera frame (from its depth).
  Eigen::Vector3d in_camera = Eigen::Vector3d::Zero();
  /// The matched loop-side map point in the world.
  Eigen::Vector3d in_world = Eigen::Vector3d::Zero();
  /// The keypoint's pixel and virtual right coordinate u - bf / depth.
  Eigen::Vector3d uvr = Eigen::Vector3d::Zero();
  /// Pixel noise of the keypoint's level.
  double sigma = 1.0;
};

/// Settings; defaults follow ORB-SLAM2's Sim3 solver (300 iterations, 20 inliers).
struct Se3RansacSettings {
  int iterations = 300;
  double chi2 = 7.815;
  int min_inliers = 20;
  /// Baseline x fx of the virtual stereo camera.
  double bf = 0.0;
  std::uint32_t seed = 7;
};

/// The outcome.
struct Se3RansacResult {
  bool found = false;
  /// T_c_w of the current keyframe in the loop side's world.
  map::Isometry cam_from_world = map::Isometry::Identity();
  std::vector<bool> inliers;
  /// Inliers of the best hypothesis (also when not found: how close it came).
  int n_inliers = 0;
};

/// Rigid transform taking `from` onto `to` (least squares, at least 3 non-collinear points).
map::Isometry rigid_transform(const std::vector<Eigen::Vector3d>& from,
                              const std::vector<Eigen::Vector3d>& to);

/// RANSAC over `matches`; not found with fewer than `min_inliers` inliers. Throws
/// std::invalid_argument for bad settings.
Se3RansacResult se3_ransac(const std::vector<Correspondence3d>& matches,
                           const optim::Pinhole& camera, const Se3RansacSettings& settings);

}  // namespace rdh::loop
