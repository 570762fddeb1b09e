// Bundle adjustment on Ceres (ORB-SLAM2's LocalBundleAdjustment design): keyframe poses T_c_w and
// map points in the world move together to minimise the robust reprojection error of their
// observations. Some poses are held fixed (keyframes that see local points but are not local,
// and the first keyframe) so the gauge is fixed. Observations are monocular (2 residuals) or
// depth-backed with the virtual right coordinate (3 residuals), weighted by 1 / sigma.
//
// Rounds: Levenberg-Marquardt with a Huber loss (delta = sqrt(5.991) mono, sqrt(7.815) stereo);
// then every observation is classified by its chi-square (or a point behind the camera) and the
// outliers are dropped before a second solve without the robust loss. The result is the final
// poses and points and the final per-observation inlier flags (chi-square at the final estimate,
// over all observations). Observations whose point is behind the camera at the start are left
// out of the first solve and flagged outliers (not an error). Points always move, also those
// seen only by fixed poses; poses and points no observation touches come back unchanged.
// Solver: Levenberg-Marquardt on SPARSE_SCHUR (points eliminated first; SuiteSparse, else
// another sparse library, else DENSE_SCHUR), one thread when `single_thread`.
//
// Plain structs only: the map code converts to and from them, so this file knows nothing of
// keyframes or map points. Errors: std::invalid_argument for bad inputs (indices out of range,
// non-finite values, sigma <= 0, a right coordinate without bf > 0, bad camera or settings, no
// observations so nothing is free), std::runtime_error when Ceres fails.
#pragma once

#include "rdh/optim/pose_optimizer.h"
#include "rdh/optim/reprojection.h"

#include <Eigen/Core>

#include <atomic>
#include <cstddef>
#include <vector>

namespace rdh::optim {

/// A camera pose in the problem.
struct BaPose {
  /// T_c_w as [angle-axis (3), translation (3)].
  PoseVector cam_from_world{};
  /// Held constant.
  bool fixed = false;
};

/// One observation of point `point` by pose `pose`.
struct BaObservation {
  std::size_t pose = 0;
  std::size_t point = 0;
  /// Observed pixel (u, v).
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  /// Depth-backed (has a virtual right coordinate).
  bool stereo = false;
  /// u - bf / depth, used only when `stereo`.
  double u_right = 0.0;
  /// Pixel noise (scale_factor^level).
  double sigma = 1.0;
};

/// Settings; defaults are ORB-SLAM2's local BA.
struct BaSettings {
  /// Iterations of the first (robust) solve and of the second (outliers removed) solve.
  int iterations_first = 5;
  int iterations_second = 10;
  /// Skip the second solve.
  bool single_round = false;
  double chi2_mono = 5.991;
  double chi2_stereo = 7.815;
  /// Baseline x fx of the virtual stereo camera.
  double bf = 0.0;
  /// Weight of a depth-backed observation's disparity (`depth_residual`; 0 = ORB-SLAM2's u_R).
  double disparity_weight = 0.0;
  /// Use a single thread and fixed ordering so the result is bit-for-bit repeatable.
  bool single_thread = true;
  /// When set and true, Ceres stops after the current iteration (global BA interrupted by a
  /// new loop); the caller should drop the result.
  const std::atomic<bool>* abort = nullptr;
};

/// The outcome: poses and points in input order, one flag per observation.
struct BaResult {
  std::vector<PoseVector> cam_from_world;
  std::vector<Eigen::Vector3d> points_in_world;
  std::vector<bool> inliers;
  int n_inliers = 0;
  /// Ceres's initial and final cost (of the last solve).
  double initial_cost = 0.0;
  double final_cost = 0.0;
};

/// Run the adjustment.
BaResult bundle_adjust(const std::vector<BaPose>& poses,
                       const std::vector<Eigen::Vector3d>& points_in_world,
                       const std::vector<BaObservation>& observations, const Pinhole& camera,
                       const BaSettings& settings);

}  // namespace rdh::optim
