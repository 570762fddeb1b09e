// Derivative checks of the Ceres costs: pose-only reprojection, two-block bundle adjustment and
// the pose graph's relative-pose edge, each AutoDiff functor against Ceres's central
// differences of the same functor.
#include "../convert.h"
#include "rdh/ffi/guard.h"
#include "rdh/ffi/test_hooks.h"
#include "rdh/loop/pose_graph.h"
#include "rdh/map/se3.h"
#include "rdh/optim/ba_costs.h"
#include "rdh/optim/jacobian_check.h"
#include "rdhslam/src/ffi.rs.h"

#include <memory>
#include <stdexcept>
#include <vector>

namespace rdh::ffi {
namespace {

/// One block's derivative check; `residuals` is the cost's residual count.
JacobianCheck to_check(const rdh::optim::JacobianComparison& c, int residuals) {
  JacobianCheck out;
  out.max_abs_error = c.max_abs_error;
  out.relative_error = c.relative_error;
  out.residual_difference = c.residual_difference;
  out.residuals = static_cast<std::size_t>(residuals);
  return out;
}

}  // namespace

JacobianCheck check_reprojection_jacobian(const PoseObservation& observation,
                                          const PinholeParams& camera, double bf,
                                          double disparity_weight, const PoseVector& pose) {
  return guarded("check_reprojection_jacobian", [&] {
    const auto o = to_observation(observation);
    const auto cam = to_pinhole(camera);
    if (!(o.sigma > 0))
      throw std::invalid_argument("check_reprojection_jacobian: sigma must be > 0");
    std::unique_ptr<ceres::CostFunction> analytic;
    std::unique_ptr<ceres::CostFunction> numeric;
    if (o.stereo) {
      const Eigen::Vector3d uvr(o.pixel.x(), o.pixel.y(), o.u_right);
      analytic.reset(
          rdh::optim::make_stereo_cost(o.point_in_world, uvr, cam, bf, o.sigma, disparity_weight));
      numeric.reset(rdh::optim::make_stereo_cost_numeric(o.point_in_world, uvr, cam, bf, o.sigma,
                                                         disparity_weight));
    } else {
      analytic.reset(rdh::optim::make_mono_cost(o.point_in_world, o.pixel, cam, o.sigma));
      numeric.reset(rdh::optim::make_mono_cost_numeric(o.point_in_world, o.pixel, cam, o.sigma));
    }
    const auto p = to_pose(pose);
    const auto c =
        rdh::optim::compare_jacobians(*analytic, *numeric, std::vector<double>(p.begin(), p.end()));
    return to_check(c, analytic->num_residuals());
  });
}

BaJacobianCheck check_ba_jacobian(const PoseObservation& observation, const PinholeParams& camera,
                                  double bf, double disparity_weight, const PoseVector& pose) {
  return guarded("check_ba_jacobian", [&] {
    const auto cam = to_pinhole(camera);
    if (!(observation.sigma > 0)) {
      throw std::invalid_argument("check_ba_jacobian: sigma must be > 0");
    }
    const Eigen::Vector2d uv(observation.u, observation.v);
    std::unique_ptr<ceres::CostFunction> analytic;
    std::unique_ptr<ceres::CostFunction> numeric;
    if (observation.stereo) {
      const Eigen::Vector3d uvr(observation.u, observation.v, observation.u_right);
      analytic.reset(
          rdh::optim::make_ba_stereo_cost(uvr, cam, bf, observation.sigma, disparity_weight));
      numeric.reset(rdh::optim::make_ba_stereo_cost_numeric(uvr, cam, bf, observation.sigma,
                                                            disparity_weight));
    } else {
      analytic.reset(rdh::optim::make_ba_mono_cost(uv, cam, observation.sigma));
      numeric.reset(rdh::optim::make_ba_mono_cost_numeric(uv, cam, observation.sigma));
    }
    const auto p = to_pose(pose);
    const auto& x = observation.point_in_world;
    const auto c = rdh::optim::compare_block_jacobians(
        *analytic, *numeric, {std::vector<double>(p.begin(), p.end()), {x[0], x[1], x[2]}});
    BaJacobianCheck out;
    const int m = analytic->num_residuals();
    out.pose = to_check(c.blocks.at(0), m);
    out.point = to_check(c.blocks.at(1), m);
    return out;
  });
}

PoseGraphJacobianCheck check_pose_graph_jacobian(const PoseVector& pose_i, const PoseVector& pose_j,
                                                 const PoseVector& measured_i_from_j,
                                                 double weight) {
  return guarded("check_pose_graph_jacobian", [&] {
    if (!(weight > 0)) throw std::invalid_argument("check_pose_graph_jacobian: weight must be > 0");
    const auto m = rdh::map::from_pose_vector(to_pose(measured_i_from_j));
    std::unique_ptr<ceres::CostFunction> analytic(rdh::loop::make_relative_pose_cost(m, weight));
    std::unique_ptr<ceres::CostFunction> numeric(
        rdh::loop::make_relative_pose_cost_numeric(m, weight));
    const auto a = to_pose(pose_i);
    const auto b = to_pose(pose_j);
    const auto c = rdh::optim::compare_block_jacobians(
        *analytic, *numeric,
        {std::vector<double>(a.begin(), a.end()), std::vector<double>(b.begin(), b.end())});
    PoseGraphJacobianCheck out;
    out.pose_i = to_check(c.blocks.at(0), 6);
    out.pose_j = to_check(c.blocks.at(1), 6);
    return out;
  });
}

}  // namespace rdh::ffi
