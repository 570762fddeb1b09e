// The features of one RGB-D frame as the SLAM core uses them: ORB keypoints (undistorted pixels;
// the images handed to the core are undistorted), descriptors, the depth at each keypoint and
// ORB-SLAM2's RGB-D virtual-stereo right coordinate u_R = u - bf / z, plus a grid of cells for
// radius searches. Shared by frames and keyframes.
#pragma once

#include "rdh/optim/pinhole.h"
#include "rdh/orb/types.h"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace rdh::map {

/// The pinhole with what the features also depend on: the image size and the depth range.
struct FeatureCamera : optim::Pinhole {
  int width = 0;
  int height = 0;
  /// Virtual stereo baseline x fx (pixels x metres).
  double bf = 0.0;
  /// Weight of a depth-backed keypoint's disparity in pose and bundle adjustment
  /// (`optim::depth_residual`; 0 = ORB-SLAM2's virtual right coordinate).
  double disparity_weight = 0.0;
  /// Depth accepted as a measurement, metres.
  double min_depth = 0.0;
  double max_depth = 0.0;
};

/// Grid cells over the image for radius searches.
constexpr int kGridCols = 64;
constexpr int kGridRows = 48;

/// Keypoints with depth and their search grid.
struct FrameFeatures {
  std::vector<orb::Keypoint> keys;
  /// 32 bytes per keypoint.
  std::vector<std::uint8_t> descriptors;
  /// Depth at each keypoint, metres; 0 = none.
  std::vector<double> depth;
  /// u - bf / depth; negative when there is no depth.
  std::vector<double> u_right;
  /// Keypoints in pixels the thermal camera does not see, when the settings ask for the
  /// geometric check (empty otherwise: no keypoint is).
  std::vector<bool> unknown;
  /// Per-level scale factors and 1 / sigma^2 (sigma = scale^level).
  std::vector<double> scales;
  std::vector<double> inv_sigma2;
  double log_scale = 0.0;
  /// Keypoint indices per cell, row-major kGridRows x kGridCols.
  std::vector<std::vector<std::size_t>> grid;
  FeatureCamera camera;

  std::size_t size() const { return keys.size(); }
  const std::uint8_t* descriptor(std::size_t i) const {
    return descriptors.data() + orb::kDescriptorBytes * i;
  }
  /// The keypoint lifted to the camera frame with its depth (requires depth[i] > 0).
  Eigen::Vector3d unproject(std::size_t i) const;
  /// Keypoints within radius r of (x, y) with level in [min_level, max_level] (max_level < 0:
  /// no upper bound).
  std::vector<std::size_t> in_area(double x, double y, double r, int min_level,
                                   int max_level) const;
  bool in_unknown(std::size_t i) const { return i < unknown.size() && unknown[i]; }
  /// Whether world point `x` seen from `cam_from_world` reprojects onto keypoint i within the
  /// 95 % chi-square bound of its level (2 dof, or 3 with the virtual right coordinate).
  bool reprojects(std::size_t i, const Eigen::Isometry3d& cam_from_world,
                  const Eigen::Vector3d& x) const;
  /// Whether the pixel lies in the image.
  bool in_image(double u, double v) const {
    return u >= 0 && v >= 0 && u < camera.width && v < camera.height;
  }
};

/// Build the features from an extraction and the depth image (CV_32F metres, same size as the
/// image the keypoints came from).
FrameFeatures make_features(orb::Features&& extracted, const std::vector<float>& depth_at_keys,
                            const FeatureCamera& camera, const orb::OrbSettings& orb);

}  // namespace rdh::map
