// Pose-only optimisation (ORB-SLAM2's PoseOptimization design on Ceres): the map points are
// fixed, only T_c_w moves. Each observation is monocular (2 residuals) or depth-backed with the
// virtual right coordinate (3 residuals), weighted by 1 / sigma.
//
// Rounds: each round solves with Levenberg-Marquardt (Huber loss, delta = sqrt(chi2 threshold):
// sqrt(5.991) mono, sqrt(7.815) stereo) over the observations currently classed inliers, then
// classifies every observation again by its chi-square at the new pose (chi2 > threshold or
// behind the camera = outlier); the robust loss is dropped from the third round on, as ORB-SLAM2
// does. The result is the pose after the last round and the last classification.
//
// Errors: std::invalid_argument for bad inputs (fewer than 3 observations, non-finite values,
// sigma <= 0, bad camera or settings); std::runtime_error when Ceres reports a failure.
#pragma once

#include "rdh/optim/reprojection.h"

#include <Eigen/Core>

#include <array>
#include <vector>

namespace rdh::optim {

/// One observation of a fixed world point.
struct PoseObservation {
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();
  /// Observed pixel (u, v).
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  /// Whether the observation is depth-backed (has a virtual right coordinate).
  bool stereo = false;
  /// Virtual right coordinate u - bf / depth (used only when `stereo`; may be negative).
  double u_right = 0.0;
  /// Pixel noise (ORB-SLAM2: scale_factor^level).
  double sigma = 1.0;
};

/// Settings; defaults are ORB-SLAM2's.
struct PoseOptimSettings {
  int rounds = 4;
  int iterations_per_round = 10;
  double chi2_mono = 5.991;
  double chi2_stereo = 7.815;
  /// Huber loss in the first two rounds.
  bool robust = true;
  /// Baseline x fx of the virtual stereo camera (needed when any observation is stereo).
  double bf = 0.0;
  /// Weight of a depth-backed observation's disparity (`depth_residual`; 0 = ORB-SLAM2's u_R).
  double disparity_weight = 0.0;
};

/// A pose T_c_w as [angle-axis (3), translation (3)].
using PoseVector = std::array<double, 6>;

/// The outcome.
struct PoseOptimResult {
  PoseVector cam_from_world{};
  std::vector<bool> inliers;
  int n_inliers = 0;
  /// Ceres's final cost of the last round: 0.5 * sum of (robustified) squared residuals.
  double final_cost = 0.0;
  /// Sum of the chi-square values of the final inliers at the final pose.
  double inlier_chi2 = 0.0;
};

/// Optimise the pose from `initial`.
PoseOptimResult optimize_pose(const std::vector<PoseObservation>& observations,
                              const Pinhole& camera, const PoseVector& initial,
                              const PoseOptimSettings& settings);

/// Chi-square of one observation at `pose`; +infinity when the point is behind the camera.
double observation_chi2(const PoseObservation& obs, const Pinhole& camera, double bf,
                        const PoseVector& pose, double disparity_weight = 0.0);

}  // namespace rdh::optim
