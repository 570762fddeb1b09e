#include "rdh/optim/pose_optimizer.h"

#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace rdh::optim {
namespace {

bool finite(const Eigen::Vector3d& v) { return v.allFinite(); }

void validate(const std::vector<PoseObservation>& obs, const Pinhole& cam, const PoseVector& pose,
              const PoseOptimSettings& s) {
  const auto bad = [](const std::string& m) { throw std::invalid_argument("optimize_pose: " + m); };
  if (!(std::isfinite(cam.fx) && cam.fx > 0 && std::isfinite(cam.fy) && cam.fy > 0 &&
        std::isfinite(cam.cx) && std::isfinite(cam.cy))) {
    bad("camera intrinsics must be finite with fx, fy > 0");
  }
  for (double p : pose) {
    if (!std::isfinite(p)) bad("initial pose is not finite");
  }
  if (s.rounds < 1 || s.rounds > 100)
    bad("rounds must be in 1..=100 (got " + std::to_string(s.rounds) + ")");
  if (s.iterations_per_round < 1 || s.iterations_per_round > 1000) {
    bad("iterations_per_round must be in 1..=1000 (got " + std::to_string(s.iterations_per_round) +
        ")");
  }
  if (!(s.chi2_mono > 0 && std::isfinite(s.chi2_mono) && s.chi2_stereo > 0 &&
        std::isfinite(s.chi2_stereo))) {
    bad("chi-square thresholds must be finite and > 0");
  }
  if (obs.size() < 3) {
    bad("needs at least 3 observations (got " + std::to_string(obs.size()) + ")");
  }
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const auto& o = obs[i];
    if (!finite(o.point_in_world) || !o.pixel.allFinite() || !std::isfinite(o.u_right)) {
      bad("observation " + std::to_string(i) + " is not finite");
    }
    if (!(o.sigma > 0 && std::isfinite(o.sigma))) {
      bad("observation " + std::to_string(i) + " has sigma " + std::to_string(o.sigma) +
          " (must be finite and > 0)");
    }
    if (o.stereo && !(s.bf > 0 && std::isfinite(s.bf))) {
      bad("observation " + std::to_string(i) +
          " has a right coordinate but bf is not finite and > 0");
    }
  }
}

bool is_stereo(const PoseObservation& o) { return o.stereo; }

}  // namespace

double observation_chi2(const PoseObservation& o, const Pinhole& cam, double bf,
                        const PoseVector& pose, double disparity_weight) {
  double r[3] = {0.0, 0.0, 0.0};
  bool ok = false;
  if (is_stereo(o)) {
    const StereoReprojection f(o.point_in_world, {o.pixel.x(), o.pixel.y(), o.u_right}, cam, bf,
                               o.sigma, disparity_weight);
    ok = f(pose.data(), r);
  } else {
    const MonoReprojection f(o.point_in_world, o.pixel, cam, o.sigma);
    ok = f(pose.data(), r);
  }
  if (!ok) return std::numeric_limits<double>::infinity();
  return r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
}

PoseOptimResult optimize_pose(const std::vector<PoseObservation>& obs, const Pinhole& cam,
                              const PoseVector& initial, const PoseOptimSettings& s) {
  validate(obs, cam, initial, s);
  PoseOptimResult result;
  result.cam_from_world = initial;
  PoseVector& pose = result.cam_from_world;
  // Observations behind the camera at the start cannot enter the first solve.
  result.inliers.assign(obs.size(), true);
  for (std::size_t i = 0; i < obs.size(); ++i) {
    result.inliers[i] =
        std::isfinite(observation_chi2(obs[i], cam, s.bf, pose, s.disparity_weight));
  }

  ceres::Solver::Options options;
  // Six parameters: the normal equations are a 6x6 solve, far cheaper than a QR of the
  // 3n x 6 Jacobian, and well conditioned for a pose observed by many points.
  options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  options.max_num_iterations = s.iterations_per_round;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  options.num_threads = 1;

  // The costs and losses are made once and shared by every round's problem (a round only
  // changes which observations take part), so the problems must not delete them.
  std::vector<std::unique_ptr<ceres::CostFunction>> costs(obs.size());
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const auto& o = obs[i];
    costs[i].reset(is_stereo(o)
                       ? make_stereo_cost(o.point_in_world, {o.pixel.x(), o.pixel.y(), o.u_right},
                                          cam, s.bf, o.sigma, s.disparity_weight)
                       : make_mono_cost(o.point_in_world, o.pixel, cam, o.sigma));
  }
  ceres::HuberLoss stereo_loss(std::sqrt(s.chi2_stereo));
  ceres::HuberLoss mono_loss(std::sqrt(s.chi2_mono));
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;

  for (int round = 0; round < s.rounds; ++round) {
    const bool robust = s.robust && round < 2;
    ceres::Problem problem(problem_options);
    int used = 0;
    for (std::size_t i = 0; i < obs.size(); ++i) {
      if (!result.inliers[i]) continue;
      ceres::LossFunction* loss = nullptr;
      if (robust) loss = is_stereo(obs[i]) ? &stereo_loss : &mono_loss;
      problem.AddResidualBlock(costs[i].get(), loss, pose.data());
      ++used;
    }
    if (used < 3) break;  // too few inliers left: keep the last pose and classification
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    if (summary.termination_type == ceres::FAILURE) {
      throw std::runtime_error("optimize_pose: Ceres failed in round " + std::to_string(round) +
                               ": " + summary.message);
    }
    result.final_cost = summary.final_cost;
    for (std::size_t i = 0; i < obs.size(); ++i) {
      const double chi2 = observation_chi2(obs[i], cam, s.bf, pose, s.disparity_weight);
      const double threshold = is_stereo(obs[i]) ? s.chi2_stereo : s.chi2_mono;
      result.inliers[i] = chi2 <= threshold;
    }
  }
  result.n_inliers = 0;
  result.inlier_chi2 = 0.0;
  for (std::size_t i = 0; i < obs.size(); ++i) {
    if (!result.inliers[i]) continue;
    ++result.n_inliers;
    result.inlier_chi2 += observation_chi2(obs[i], cam, s.bf, pose, s.disparity_weight);
  }
  return result;
}

}  // namespace rdh::optim
