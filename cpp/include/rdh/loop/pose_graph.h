// Pose-graph optimisation of the essential graph on Ceres (ORB-SLAM2's OptimizeEssentialGraph
// design in SE(3): RGB-D has no scale drift). Each vertex is a keyframe pose T_c_w as
// [angle-axis, translation]; each edge (i, j) carries the measured relative pose
// T_ij = T_i T_j^-1 (camera i from camera j) and the residual is the 6-vector
// [log rotation (rad), translation (m)] of T_ij^-1 T_i T_j^-1, times the edge weight.
// Levenberg-Marquardt with a sparse Cholesky solver; some vertices are held fixed (the gauge).
#pragma once

#include "rdh/map/se3.h"

#include <ceres/ceres.h>

#include <Eigen/Geometry>

#include <cstddef>
#include <utility>
#include <vector>

namespace rdh::loop {

/// The relative-pose residual over blocks (pose_i 6, pose_j 6).
struct RelativePoseError {
  RelativePoseError(const map::Isometry& measured_i_from_j, double weight)
      : q_m_(measured_i_from_j.rotation()),
        t_m_(measured_i_from_j.translation()),
        weight_(weight) {}

  template <typename T>
  bool operator()(const T* pose_i, const T* pose_j, T* residual) const {
    T qi[4];
    T qj[4];
    ceres::AngleAxisToQuaternion(pose_i, qi);
    ceres::AngleAxisToQuaternion(pose_j, qj);
    const Eigen::Quaternion<T> r_i(qi[0], qi[1], qi[2], qi[3]);
    const Eigen::Quaternion<T> r_j(qj[0], qj[1], qj[2], qj[3]);
    const Eigen::Matrix<T, 3, 1> t_i(pose_i[3], pose_i[4], pose_i[5]);
    const Eigen::Matrix<T, 3, 1> t_j(pose_j[3], pose_j[4], pose_j[5]);
    // T_i T_j^-1 = (R_i R_j^T, t_i - R_i R_j^T t_j).
    const Eigen::Quaternion<T> r_ij = r_i * r_j.conjugate();
    const Eigen::Matrix<T, 3, 1> t_ij = t_i - r_ij * t_j;
    const Eigen::Quaternion<T> q_m_inv = q_m_.conjugate().cast<T>();
    const Eigen::Quaternion<T> r_e = q_m_inv * r_ij;
    const Eigen::Matrix<T, 3, 1> t_e = q_m_inv * (t_ij - t_m_.cast<T>());
    const T q_e[4] = {r_e.w(), r_e.x(), r_e.y(), r_e.z()};
    ceres::QuaternionToAngleAxis(q_e, residual);
    for (int k = 0; k < 3; ++k) {
      residual[k] *= T(weight_);
      residual[3 + k] = t_e[k] * T(weight_);
    }
    return true;
  }

  Eigen::Quaterniond q_m_;
  Eigen::Vector3d t_m_;
  double weight_;
};

/// AutoDiff cost of an edge (blocks: pose_i 6, pose_j 6).
ceres::CostFunction* make_relative_pose_cost(const map::Isometry& measured_i_from_j, double weight);
/// Central-difference cost of the same functor (derivative checks).
ceres::CostFunction* make_relative_pose_cost_numeric(const map::Isometry& measured_i_from_j,
                                                     double weight);

/// An edge of the graph.
struct PoseGraphEdge {
  std::size_t i = 0;
  std::size_t j = 0;
  /// Measured T_i T_j^-1.
  map::Isometry i_from_j = map::Isometry::Identity();
  double weight = 1.0;
};

/// Solver settings (ORB-SLAM2 runs 20 iterations).
struct PoseGraphSettings {
  int iterations = 20;
  bool deterministic = true;
};

/// Optimise `cam_from_world` in place; vertices flagged in `fixed` stay. Throws
/// std::invalid_argument for bad indices or no free vertex, std::runtime_error when Ceres fails.
/// Returns Ceres's {initial, final} cost.
std::pair<double, double> optimise_pose_graph(std::vector<map::Isometry>& cam_from_world,
                                              const std::vector<bool>& fixed,
                                              const std::vector<PoseGraphEdge>& edges,
                                              const PoseGraphSettings& settings);

}  // namespace rdh::loop
