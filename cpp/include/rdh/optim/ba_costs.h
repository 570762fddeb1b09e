// Reprojection residuals of bundle adjustment: the same pinhole / virtual-stereo model as
// rdh/optim/reprojection.h, but the world point is a second parameter block, so both the pose
// and the point move (ORB-SLAM2's EdgeSE3ProjectXYZ and EdgeStereoSE3ProjectXYZ, written as Ceres
// AutoDiff functors).
//
// Blocks: pose [angle-axis (3), translation (3)] of T_c_w, then point p_w (3), world frame.
// Residuals (observed - predicted) / noise: (u, v) for a monocular observation, (u, v) and the
// depth (`depth_residual`: u_R = u - bf / z, or the disparity alone) for a depth-backed one.
// A point at z <= kMinDepth fails the evaluation.
#pragma once

#include "rdh/optim/reprojection.h"

#include <ceres/ceres.h>

#include <Eigen/Core>

namespace rdh::optim {

/// Two residuals over blocks (pose 6, point 3): observed pixel minus projection, over sigma.
struct MonoPointReprojection {
  MonoPointReprojection(const Eigen::Vector2d& uv, const Pinhole& cam, double sigma)
      : uv_(uv), cam_(cam), inv_sigma_(1.0 / sigma) {}

  template <typename T>
  bool operator()(const T* pose, const T* p_w, T* residual) const {
    T p_c[3];
    transform_point(pose, p_w, p_c);
    if (!(p_c[2] > T(kMinDepth))) return false;
    const T inv_z = T(1.0) / p_c[2];
    residual[0] = (T(uv_.x()) - (T(cam_.fx) * p_c[0] * inv_z + T(cam_.cx))) * T(inv_sigma_);
    residual[1] = (T(uv_.y()) - (T(cam_.fy) * p_c[1] * inv_z + T(cam_.cy))) * T(inv_sigma_);
    return true;
  }

  Eigen::Vector2d uv_;
  Pinhole cam_;
  double inv_sigma_;
};

/// Three residuals over blocks (pose 6, point 3): (u, v) and the depth (`depth_residual`).
struct StereoPointReprojection {
  StereoPointReprojection(const Eigen::Vector3d& uvr, const Pinhole& cam, double bf, double sigma,
                          double disparity_weight = 0.0)
      : uvr_(uvr),
        cam_(cam),
        bf_(bf),
        inv_sigma_(1.0 / sigma),
        disparity_weight_(disparity_weight) {}

  template <typename T>
  bool operator()(const T* pose, const T* p_w, T* residual) const {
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

  Eigen::Vector3d uvr_;
  Pinhole cam_;
  double bf_;
  double inv_sigma_;
  double disparity_weight_;
};

/// AutoDiff cost of a monocular BA observation (blocks: pose 6, point 3).
ceres::CostFunction* make_ba_mono_cost(const Eigen::Vector2d& uv, const Pinhole& cam, double sigma);

/// AutoDiff cost of a depth-backed BA observation, uvr = (u, v, u_R).
ceres::CostFunction* make_ba_stereo_cost(const Eigen::Vector3d& uvr, const Pinhole& cam, double bf,
                                         double sigma, double disparity_weight = 0.0);

/// Central-difference cost of the monocular BA functor (for derivative checks).
ceres::CostFunction* make_ba_mono_cost_numeric(const Eigen::Vector2d& uv, const Pinhole& cam,
                                               double sigma);

/// Central-difference cost of the depth-backed BA functor.
ceres::CostFunction* make_ba_stereo_cost_numeric(const Eigen::Vector3d& uvr, const Pinhole& cam,
                                                 double bf, double sigma,
                                                 double disparity_weight = 0.0);

}  // namespace rdh::optim
