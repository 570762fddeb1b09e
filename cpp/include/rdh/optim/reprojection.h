// Reprojection residuals of a pinhole camera observing a fixed world point (ORB-SLAM2's pose-only
// edges, written as Ceres AutoDiff functors).
//
// Model: the camera pose is T_c_w as a 6-vector [angle-axis (3), translation (3)]:
// p_c = R(aa) p_w + t. Pixels: u = fx x/z + cx, v = fy y/z + cy (images are undistorted before
// SLAM). A depth-backed (RGB-D) observation carries ORB-SLAM2's virtual-stereo right coordinate
// u_R = u - bf / z_measured, bf = baseline x fx, as a third residual (`depth_residual`: ORB-SLAM2's
// u_R, or the disparity u - u_R = bf / z with its own weight).
// Residuals are (observed - predicted) / noise, so their squared norm is the chi-square
// statistic with 2 (mono) or 3 (stereo) degrees of freedom when sigma is the pixel noise
// (ORB-SLAM2: sigma = scale^level). A point at z <= kMinDepth fails the evaluation (Ceres then
// rejects the step).
#pragma once

#include "rdh/optim/pinhole.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Core>

namespace rdh::optim {

/// Depth below which a point counts as behind the camera, metres.
constexpr double kMinDepth = 1e-6;

/// The third residual of a depth-backed observation, over its noise. `disparity_weight` 0 is
/// ORB-SLAM2's: u_R against u - bf / z, as noisy as a pixel, which models a depth noise of
/// z^2 sigma / bf (0.54 m at 4 m for a 0.08 m virtual baseline at fx 370, about a hundred times
/// a Kinect V2's). A weight w > 0 compares the disparity u - u_R = bf / z alone (u_R was made
/// from the same u, so it carries no pixel error) with the noise sigma / w: depth noise
/// z^2 sigma / (w bf), for w = 10 at fx 370 z^2 x 3.4 mm/m^2, a structured-light Kinect's
/// order (about 1.6 mm/m^2: 4 cm at 5 m, Khoshelham and Elberink 2012).
template <typename T>
T depth_residual(double u_observed, double u_right_observed, double bf, const T& u, const T& inv_z,
                 double inv_sigma, double disparity_weight) {
  if (disparity_weight > 0) {
    return (T(u_observed - u_right_observed) - T(bf) * inv_z) * T(inv_sigma * disparity_weight);
  }
  return (T(u_right_observed) - (u - T(bf) * inv_z)) * T(inv_sigma);
}

/// p_c = R(aa) p_w + t for a pose block [aa, t].
template <typename T>
void transform_point(const T* pose, const T* p_w, T* p_c) {
  ceres::AngleAxisRotatePoint(pose, p_w, p_c);
  p_c[0] += pose[3];
  p_c[1] += pose[4];
  p_c[2] += pose[5];
}

/// Two residuals: the observed pixel minus the projection, over sigma.
struct MonoReprojection {
  MonoReprojection(const Eigen::Vector3d& p_w, const Eigen::Vector2d& uv, const Pinhole& cam,
                   double sigma)
      : p_w_(p_w), uv_(uv), cam_(cam), inv_sigma_(1.0 / sigma) {}

  template <typename T>
  bool operator()(const T* pose, T* residual) const {
    const T p_w[3] = {T(p_w_.x()), T(p_w_.y()), T(p_w_.z())};
    T p_c[3];
    transform_point(pose, p_w, p_c);
    if (!(p_c[2] > T(kMinDepth))) return false;
    const T inv_z = T(1.0) / p_c[2];
    residual[0] = (T(uv_.x()) - (T(cam_.fx) * p_c[0] * inv_z + T(cam_.cx))) * T(inv_sigma_);
    residual[1] = (T(uv_.y()) - (T(cam_.fy) * p_c[1] * inv_z + T(cam_.cy))) * T(inv_sigma_);
    return true;
  }

  Eigen::Vector3d p_w_;
  Eigen::Vector2d uv_;
  Pinhole cam_;
  double inv_sigma_;
};

/// Three residuals: pixel (u, v) and the depth (`depth_residual`).
struct StereoReprojection {
  StereoReprojection(const Eigen::Vector3d& p_w, const Eigen::Vector3d& uvr, const Pinhole& cam,
                     double bf, double sigma, double disparity_weight = 0.0)
      : p_w_(p_w),
        uvr_(uvr),
        cam_(cam),
        bf_(bf),
        inv_sigma_(1.0 / sigma),
        disparity_weight_(disparity_weight) {}

  template <typename T>
  bool operator()(const T* pose, T* residual) const {
    const T p_w[3] = {T(p_w_.x()), T(p_w_.y()), T(p_w_.z())};
    T p_c[3];
    transform_point(pose, p_w, p_c);
    if (!(p_c[2] > T(kMinDepth))) return false;
    const T inv_z = T(1.0) / p_c[2];
    const T u = T(cam_.fx) * p_c[0] * inv_z + T(cam_.cx);
    const T v = T(cam_.fy) * p_c[1] * inv_z + T(cam_.cy);
    residual[0] = (T(uvr_.x()) - u) * T(inv_sigma_);
    residual[1] = (T(uvr_.y()) - v) * T(inv_sigma_);
    residual[2] = depth_residual(uvr_.x(), uvr_.z(), bf_, u, inv_z, inv_sigma_, disparity_weight_);
    return true;
  }

  Eigen::Vector3d p_w_;
  Eigen::Vector3d uvr_;
  Pinhole cam_;
  double bf_;
  double inv_sigma_;
  double disparity_weight_;
};

/// AutoDiff cost of a monocular observation (caller owns the result, or hands it to a Problem).
ceres::CostFunction* make_mono_cost(const Eigen::Vector3d& p_w, const Eigen::Vector2d& uv,
                                    const Pinhole& cam, double sigma);

/// AutoDiff cost of a depth-backed (virtual stereo) observation.
ceres::CostFunction* make_stereo_cost(const Eigen::Vector3d& p_w, const Eigen::Vector3d& uvr,
                                      const Pinhole& cam, double bf, double sigma,
                                      double disparity_weight = 0.0);

/// Central-difference cost of the same functors (for derivative checks).
ceres::CostFunction* make_mono_cost_numeric(const Eigen::Vector3d& p_w, const Eigen::Vector2d& uv,
                                            const Pinhole& cam, double sigma);

/// Central-difference cost of the virtual-stereo functor.
ceres::CostFunction* make_stereo_cost_numeric(const Eigen::Vector3d& p_w,
                                              const Eigen::Vector3d& uvr, const Pinhole& cam,
                                              double bf, double sigma,
                                              double disparity_weight = 0.0);

}  // namespace rdh::optim
