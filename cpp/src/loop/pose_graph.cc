#include "rdh/loop/pose_graph.h"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <thread>

namespace rdh::loop {

ceres::CostFunction* make_relative_pose_cost(const map::Isometry& measured_i_from_j,
                                             double weight) {
  return new ceres::AutoDiffCostFunction<RelativePoseError, 6, 6, 6>(
      new RelativePoseError(measured_i_from_j, weight));
}

ceres::CostFunction* make_relative_pose_cost_numeric(const map::Isometry& measured_i_from_j,
                                                     double weight) {
  return new ceres::NumericDiffCostFunction<RelativePoseError, ceres::CENTRAL, 6, 6, 6>(
      new RelativePoseError(measured_i_from_j, weight));
}

std::pair<double, double> optimise_pose_graph(std::vector<map::Isometry>& cam_from_world,
                                              const std::vector<bool>& fixed,
                                              const std::vector<PoseGraphEdge>& edges,
                                              const PoseGraphSettings& settings) {
  const std::size_t n = cam_from_world.size();
  if (fixed.size() != n) throw std::invalid_argument("pose graph: one fixed flag per vertex");
  if (settings.iterations < 1) throw std::invalid_argument("pose graph: iterations must be >= 1");
  if (std::all_of(fixed.begin(), fixed.end(), [](bool f) { return f; })) {
    throw std::invalid_argument("pose graph: no free vertex");
  }
  std::vector<optim::PoseVector> x;
  x.reserve(n);
  for (const auto& t : cam_from_world) x.push_back(map::to_pose_vector(t));
  ceres::Problem problem;
  std::vector<bool> used(n, false);
  for (const auto& e : edges) {
    if (e.i >= n || e.j >= n || e.i == e.j) {
      throw std::invalid_argument("pose graph: edge (" + std::to_string(e.i) + ", " +
                                  std::to_string(e.j) + ") is not between two of " +
                                  std::to_string(n) + " vertices");
    }
    if (!(e.weight > 0)) throw std::invalid_argument("pose graph: edge weight must be > 0");
    problem.AddResidualBlock(make_relative_pose_cost(e.i_from_j, e.weight), nullptr, x[e.i].data(),
                             x[e.j].data());
    used[e.i] = used[e.j] = true;
  }
  if (edges.empty()) return {0.0, 0.0};
  for (std::size_t k = 0; k < n; ++k) {
    if (used[k] && fixed[k]) problem.SetParameterBlockConstant(x[k].data());
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  if (!ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) &&
      !ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE) &&
      !ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::CX_SPARSE)) {
    options.linear_solver_type = ceres::DENSE_QR;
  }
  options.max_num_iterations = settings.iterations;
  options.logging_type = ceres::SILENT;
  options.num_threads = settings.deterministic
                            ? 1
                            : static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  if (summary.termination_type == ceres::FAILURE) {
    throw std::runtime_error("pose graph: Ceres failed: " + summary.message);
  }
  for (std::size_t k = 0; k < n; ++k) {
    if (used[k]) cam_from_world[k] = map::from_pose_vector(x[k]);
  }
  return {summary.initial_cost, summary.final_cost};
}

}  // namespace rdh::loop
