#include "rdh/ffi/optim.h"

#include "convert.h"
#include "rdh/ffi/guard.h"
#include "rdh/optim/jacobian_check.h"
#include "rdh/optim/pose_optimizer.h"
#include "rdhslam/src/ffi.rs.h"

#include <memory>
#include <stdexcept>
#include <vector>

namespace rdh::ffi {
namespace {

rdh::optim::PoseObservation to_observation(const PoseObservation& o) {
  rdh::optim::PoseObservation out;
  out.point_in_world = {o.point_in_world[0], o.point_in_world[1], o.point_in_world[2]};
  out.pixel = {o.u, o.v};
  out.stereo = o.stereo;
  out.u_right = o.u_right;
  out.sigma = o.sigma;
  return out;
}

}  // namespace

PoseResult optimize_pose(rust::Slice<const PoseObservation> observations,
                         const PinholeParams& camera, const PoseVector& initial,
                         const PoseOptimSettings& settings) {
  return guarded("optimize_pose", [&] {
    std::vector<rdh::optim::PoseObservation> obs;
    obs.reserve(observations.size());
    for (const auto& o : observations) obs.push_back(to_observation(o));
    rdh::optim::PoseOptimSettings s;
    s.rounds = settings.rounds;
    s.iterations_per_round = settings.iterations_per_round;
    s.chi2_mono = settings.chi2_mono;
    s.chi2_stereo = settings.chi2_stereo;
    s.robust = settings.robust;
    s.bf = settings.bf;
    const auto r = rdh::optim::optimize_pose(obs, to_pinhole(camera), to_pose(initial), s);
    PoseResult out;
    out.cam_from_world = from_pose(r.cam_from_world);
    out.inliers.reserve(r.inliers.size());
    for (bool b : r.inliers) out.inliers.push_back(b);
    out.n_inliers = static_cast<std::size_t>(r.n_inliers);
    out.final_cost = r.final_cost;
    out.inlier_chi2 = r.inlier_chi2;
    return out;
  });
}

JacobianCheck check_reprojection_jacobian(const PoseObservation& observation,
                                          const PinholeParams& camera, double bf,
                                          const PoseVector& pose) {
  return guarded("check_reprojection_jacobian", [&] {
    const auto o = to_observation(observation);
    const auto cam = to_pinhole(camera);
    if (!(o.sigma > 0))
      throw std::invalid_argument("check_reprojection_jacobian: sigma must be > 0");
    std::unique_ptr<ceres::CostFunction> analytic;
    std::unique_ptr<ceres::CostFunction> numeric;
    if (o.stereo) {
      const Eigen::Vector3d uvr(o.pixel.x(), o.pixel.y(), o.u_right);
      analytic.reset(rdh::optim::make_stereo_cost(o.point_in_world, uvr, cam, bf, o.sigma));
      numeric.reset(rdh::optim::make_stereo_cost_numeric(o.point_in_world, uvr, cam, bf, o.sigma));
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

}  // namespace rdh::ffi
