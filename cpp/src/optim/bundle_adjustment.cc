#include "rdh/optim/bundle_adjustment.h"

#include "rdh/optim/ba_costs.h"

#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>

namespace rdh::optim {
namespace {

[[noreturn]] void bad(const std::string& m) { throw std::invalid_argument("bundle_adjust: " + m); }

bool finite_pose(const PoseVector& p) {
  return std::all_of(p.begin(), p.end(), [](double x) { return std::isfinite(x); });
}

bool positive_finite(double x) { return std::isfinite(x) && x > 0; }

void validate(const std::vector<BaPose>& poses, const std::vector<Eigen::Vector3d>& points,
              const std::vector<BaObservation>& obs, const Pinhole& cam, const BaSettings& s) {
  if (!(positive_finite(cam.fx) && positive_finite(cam.fy) && std::isfinite(cam.cx) &&
        std::isfinite(cam.cy))) {
    bad("camera intrinsics must be finite with fx, fy > 0");
  }
  if (s.iterations_first < 1 || s.iterations_first > 1000) {
    bad("iterations_first must be in 1..=1000 (got " + std::to_string(s.iterations_first) + ")");
  }
  if (s.iterations_second < 1 || s.iterations_second > 1000) {
    bad("iterations_second must be in 1..=1000 (got " + std::to_string(s.iterations_second) + ")");
  }
  if (!(positive_finite(s.chi2_mono) && positive_finite(s.chi2_stereo))) {
    bad("chi-square thresholds must be finite and > 0");
  }
  if (!(std::isfinite(s.bf) && s.bf >= 0)) bad("bf must be finite and >= 0");
  for (std::size_t i = 0; i < poses.size(); ++i) {
    if (!finite_pose(poses[i].cam_from_world)) bad("pose " + std::to_string(i) + " is not finite");
  }
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite()) bad("point " + std::to_string(i) + " is not finite");
  }
  if (obs.empty()) bad("no observations: nothing to adjust");
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const auto& o = obs[i];
    const auto name = [i] { return "observation " + std::to_string(i); };
    if (o.pose >= poses.size()) {
      bad(name() + " refers to pose " + std::to_string(o.pose) + " of " +
          std::to_string(poses.size()));
    }
    if (o.point >= points.size()) {
      bad(name() + " refers to point " + std::to_string(o.point) + " of " +
          std::to_string(points.size()));
    }
    if (!o.pixel.allFinite() || (o.stereo && !std::isfinite(o.u_right))) {
      bad(name() + " is not finite");
    }
    if (!positive_finite(o.sigma)) {
      bad(name() + " has sigma " + std::to_string(o.sigma) + " (must be finite and > 0)");
    }
    if (o.stereo && !(s.bf > 0)) {
      bad(name() + " has a right coordinate but bf is not > 0");
    }
  }
}

/// Chi-square of one observation at the current estimate; +infinity behind the camera.
double chi2_of(const BaObservation& o, const PoseVector& pose, const Eigen::Vector3d& p_w,
               const Pinhole& cam, double bf, double disparity_weight) {
  double r[3] = {0.0, 0.0, 0.0};
  bool ok = false;
  if (o.stereo) {
    const StereoPointReprojection f({o.pixel.x(), o.pixel.y(), o.u_right}, cam, bf, o.sigma,
                                    disparity_weight);
    ok = f(pose.data(), p_w.data(), r);
  } else {
    const MonoPointReprojection f(o.pixel, cam, o.sigma);
    ok = f(pose.data(), p_w.data(), r);
  }
  if (!ok) return std::numeric_limits<double>::infinity();
  return r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
}

/// The Schur-complement solver: sparse Cholesky of the reduced camera system when Ceres has a
/// sparse library (Debian's 2.1 has SuiteSparse, CXSparse and Eigen's), else dense. For a local
/// BA (~10 poses, every pose sees most points) sparse and dense cost the same (the time goes
/// into Jacobians and the point elimination); with sparse covisibility (global BA) the sparse
/// factorisation wins: 300 poses along a corridor took 3.4 s sparse against 6.8 s dense.
void choose_linear_solver(ceres::Solver::Options& options) {
  for (const auto lib : {ceres::SUITE_SPARSE, ceres::EIGEN_SPARSE, ceres::CX_SPARSE}) {
    if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(lib)) {
      options.linear_solver_type = ceres::SPARSE_SCHUR;
      options.sparse_linear_algebra_library_type = lib;
      return;
    }
  }
  options.linear_solver_type = ceres::DENSE_SCHUR;
}

/// Stops the solver between iterations when the abort flag is raised.
class AbortCallback : public ceres::IterationCallback {
 public:
  explicit AbortCallback(const std::atomic<bool>* abort) : abort_(abort) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& /*summary*/) override {
    return abort_->load() ? ceres::SOLVER_ABORT : ceres::SOLVER_CONTINUE;
  }

 private:
  const std::atomic<bool>* abort_;
};

struct RoundCost {
  double initial = 0.0;
  double final = 0.0;
};

/// One Levenberg-Marquardt solve over the observations flagged `active`, moving `poses` and
/// `points` in place. Poses flagged fixed stay constant; points always move.
RoundCost solve(const std::vector<BaPose>& input_poses, std::vector<PoseVector>& poses,
                std::vector<Eigen::Vector3d>& points, const std::vector<BaObservation>& obs,
                const std::vector<bool>& active, bool robust, int iterations, const Pinhole& cam,
                const BaSettings& s, const char* round) {
  // Declared before the problem, which only borrows them.
  ceres::HuberLoss huber_mono(std::sqrt(s.chi2_mono));
  ceres::HuberLoss huber_stereo(std::sqrt(s.chi2_stereo));
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);

  std::vector<bool> pose_used(poses.size(), false);
  std::vector<bool> point_used(points.size(), false);
  std::size_t n_blocks = 0;
  for (std::size_t i = 0; i < obs.size(); ++i) {
    if (!active[i]) continue;
    const auto& o = obs[i];
    ceres::CostFunction* cost = nullptr;
    ceres::LossFunction* loss = nullptr;
    if (o.stereo) {
      cost = make_ba_stereo_cost({o.pixel.x(), o.pixel.y(), o.u_right}, cam, s.bf, o.sigma,
                                 s.disparity_weight);
      if (robust) loss = &huber_stereo;
    } else {
      cost = make_ba_mono_cost(o.pixel, cam, o.sigma);
      if (robust) loss = &huber_mono;
    }
    problem.AddResidualBlock(cost, loss, poses[o.pose].data(), points[o.point].data());
    pose_used[o.pose] = true;
    point_used[o.point] = true;
    ++n_blocks;
  }
  if (n_blocks == 0) return {};

  // Points first (eliminated by the Schur complement), then poses.
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (std::size_t j = 0; j < points.size(); ++j) {
    if (point_used[j]) ordering->AddElementToGroup(points[j].data(), 0);
  }
  for (std::size_t k = 0; k < poses.size(); ++k) {
    if (!pose_used[k]) continue;
    ordering->AddElementToGroup(poses[k].data(), 1);
    if (input_poses[k].fixed) problem.SetParameterBlockConstant(poses[k].data());
  }

  ceres::Solver::Options options;
  choose_linear_solver(options);
  options.linear_solver_ordering = ordering;
  options.max_num_iterations = iterations;
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  options.num_threads =
      s.single_thread ? 1 : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));

  AbortCallback abort_callback(s.abort);
  if (s.abort != nullptr) options.callbacks.push_back(&abort_callback);

  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  if (summary.termination_type == ceres::FAILURE) {
    throw std::runtime_error(std::string("bundle_adjust: Ceres failed in the ") + round +
                             " solve: " + summary.message);
  }
  return {summary.initial_cost, summary.final_cost};
}

}  // namespace

BaResult bundle_adjust(const std::vector<BaPose>& poses,
                       const std::vector<Eigen::Vector3d>& points_in_world,
                       const std::vector<BaObservation>& obs, const Pinhole& cam,
                       const BaSettings& s) {
  validate(poses, points_in_world, obs, cam, s);
  BaResult result;
  result.cam_from_world.reserve(poses.size());
  for (const auto& p : poses) result.cam_from_world.push_back(p.cam_from_world);
  result.points_in_world = points_in_world;
  auto& est_poses = result.cam_from_world;
  auto& est_points = result.points_in_world;

  const auto chi2 = [&](std::size_t i) {
    const auto& o = obs[i];
    return chi2_of(o, est_poses[o.pose], est_points[o.point], cam, s.bf, s.disparity_weight);
  };
  const auto threshold = [&](std::size_t i) { return obs[i].stereo ? s.chi2_stereo : s.chi2_mono; };

  // Observations behind their camera at the start cannot be evaluated: not in the first solve.
  std::vector<bool> active(obs.size());
  for (std::size_t i = 0; i < obs.size(); ++i) active[i] = std::isfinite(chi2(i));

  RoundCost cost =
      solve(poses, est_poses, est_points, obs, active, true, s.iterations_first, cam, s, "first");
  if (!s.single_round) {
    for (std::size_t i = 0; i < obs.size(); ++i) active[i] = chi2(i) <= threshold(i);
    cost = solve(poses, est_poses, est_points, obs, active, false, s.iterations_second, cam, s,
                 "second");
  }
  result.initial_cost = cost.initial;
  result.final_cost = cost.final;

  result.inliers.assign(obs.size(), false);
  result.n_inliers = 0;
  for (std::size_t i = 0; i < obs.size(); ++i) {
    result.inliers[i] = chi2(i) <= threshold(i);
    if (result.inliers[i]) ++result.n_inliers;
  }
  return result;
}

}  // namespace rdh::optim
