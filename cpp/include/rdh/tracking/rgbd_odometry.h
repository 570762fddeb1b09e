// Minimal frame-to-frame RGB-D visual odometry: the first building block of tracking, not the
// ORB-SLAM2-style tracker (no map, no keyframes, no motion model, no relocalisation).
//
// Per frame: ORB features (static mask honoured); the last tracked frame's keypoints with valid
// depth are lifted to world points with its pose; they are matched to the new frame by
// brute-force Hamming with a ratio test; cv::solvePnPRansac gives the initial T_c_w, and the
// Ceres pose optimiser (Huber + chi-square rounds, virtual-stereo residuals where the new frame
// has depth) refines it. A frame with too few inliers is reported untracked and leaves the
// reference frame unchanged, so the next frame is tried against the last tracked one.
// The first frame with enough depth-backed keypoints defines the world (T_c_w = identity).
//
// Depth: CV_32F metres, 0 (or out of [min_depth, max_depth]) = no measurement, registered to
// the grey image (same size). Errors: std::invalid_argument for bad settings or images.
#pragma once

#include "rdh/optim/pose_optimizer.h"
#include "rdh/orb/types.h"

#include <opencv2/core.hpp>

#include <cstddef>
#include <vector>

namespace rdh::tracking {

/// Odometry settings.
struct OdometrySettings {
  /// Virtual stereo baseline x fx (pixels x metres).
  double bf = 0.08 * 585.0;
  /// Depth range accepted as a measurement, metres.
  double min_depth = 0.1;
  double max_depth = 6.0;
  /// Matching: ratio test and largest Hamming distance.
  float match_ratio = 0.8F;
  int match_max_distance = 80;
  /// PnP RANSAC: inlier threshold (pixels), iterations, confidence.
  double pnp_reprojection_px = 3.0;
  int pnp_iterations = 200;
  double pnp_confidence = 0.999;
  /// Fewer final inliers than this = not tracked; also the depth-backed keypoints needed to
  /// initialise.
  int min_inliers = 20;
};

/// What one call of track() did.
struct OdometryStep {
  /// T_c_w after this frame (the last tracked pose when not tracked).
  optim::PoseVector cam_from_world{};
  /// Whether this frame was tracked (or initialised the world).
  bool tracked = false;
  /// Whether this frame initialised the world.
  bool initialised = false;
  std::size_t n_features = 0;
  std::size_t n_with_depth = 0;
  std::size_t n_matches = 0;
  std::size_t n_pnp_inliers = 0;
  std::size_t n_inliers = 0;
};

/// The odometry state: the reference (last tracked) frame.
class RgbdOdometry {
 public:
  RgbdOdometry(const optim::Pinhole& camera, const orb::OrbSettings& orb,
               const OdometrySettings& settings);

  /// Track one frame; `mask` may be empty (CV_8UC1, non-zero = masked).
  OdometryStep track(const cv::Mat& gray, const cv::Mat& depth, const cv::Mat& mask);

 private:
  struct Reference {
    std::vector<cv::Point3d> points_in_world;
    std::vector<std::uint8_t> descriptors;  // 32 bytes per point
  };

  optim::Pinhole camera_;
  orb::OrbSettings orb_;
  OdometrySettings settings_;
  bool initialised_ = false;
  optim::PoseVector cam_from_world_{};
  Reference reference_;
};

/// Depth at a keypoint (nearest pixel), or 0 outside [min_depth, max_depth] / the image.
double depth_at(const cv::Mat& depth, float x, float y, double min_depth, double max_depth);

/// Correspondences that `pose` reprojects within `threshold_px`.
std::size_t count_reprojection_inliers(const std::vector<cv::Point3d>& points_in_world,
                                       const std::vector<cv::Point2d>& pixels,
                                       const optim::Pinhole& camera, const optim::PoseVector& pose,
                                       double threshold_px);

/// Initial T_c_w from 3D-2D correspondences by cv::solvePnPRansac (EPnP); `pose` is the guess
/// and is replaced only when the PnP pose reprojects at least as many correspondences within
/// the threshold. Returns that inlier count (0 when the guess was kept).
std::size_t pnp_ransac(const std::vector<cv::Point3d>& points_in_world,
                       const std::vector<cv::Point2d>& pixels, const optim::Pinhole& camera,
                       const OdometrySettings& settings, optim::PoseVector& pose);

}  // namespace rdh::tracking
