#include "rdh/optim/jacobian_check.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rdh::optim {
namespace {

/// Fill `c` from Jacobians and residuals (Frobenius norms, largest entries).
JacobianComparison compare_values(const double* ja, const double* jn, std::size_t n_jac,
                                  const std::vector<double>& ra, const std::vector<double>& rn) {
  JacobianComparison c;
  double diff2 = 0.0;
  double norm2 = 0.0;
  for (std::size_t i = 0; i < n_jac; ++i) {
    const double d = ja[i] - jn[i];
    c.max_abs_error = std::max(c.max_abs_error, std::abs(d));
    diff2 += d * d;
    norm2 += ja[i] * ja[i];
  }
  c.relative_error = std::sqrt(diff2) / std::max(std::sqrt(norm2), 1e-12);
  for (std::size_t i = 0; i < ra.size(); ++i) {
    c.residual_difference = std::max(c.residual_difference, std::abs(ra[i] - rn[i]));
  }
  return c;
}

}  // namespace

MultiBlockJacobianComparison compare_block_jacobians(
    const ceres::CostFunction& analytic, const ceres::CostFunction& numeric,
    const std::vector<std::vector<double>>& params) {
  const auto& sizes = analytic.parameter_block_sizes();
  if (sizes.empty() || numeric.parameter_block_sizes() != sizes ||
      numeric.num_residuals() != analytic.num_residuals()) {
    throw std::runtime_error("compare_jacobians: the cost functions differ in shape");
  }
  if (params.size() != sizes.size()) {
    throw std::runtime_error("compare_jacobians: expected " + std::to_string(sizes.size()) +
                             " parameter blocks, got " + std::to_string(params.size()));
  }
  const auto m = static_cast<std::size_t>(analytic.num_residuals());
  std::vector<const double*> blocks;
  std::vector<std::vector<double>> ja;
  std::vector<std::vector<double>> jn;
  std::size_t total = 0;
  for (std::size_t b = 0; b < sizes.size(); ++b) {
    const auto n = static_cast<std::size_t>(sizes[b]);
    if (params[b].size() != n) {
      throw std::runtime_error("compare_jacobians: expected " + std::to_string(n) +
                               " parameters in block " + std::to_string(b) + ", got " +
                               std::to_string(params[b].size()));
    }
    blocks.push_back(params[b].data());
    ja.emplace_back(m * n);
    jn.emplace_back(m * n);
    total += m * n;
  }
  std::vector<double*> jac_a;
  std::vector<double*> jac_n;
  for (std::size_t b = 0; b < sizes.size(); ++b) {
    jac_a.push_back(ja[b].data());
    jac_n.push_back(jn[b].data());
  }
  std::vector<double> ra(m);
  std::vector<double> rn(m);
  if (!analytic.Evaluate(blocks.data(), ra.data(), jac_a.data())) {
    throw std::runtime_error("compare_jacobians: the AutoDiff cost failed to evaluate");
  }
  if (!numeric.Evaluate(blocks.data(), rn.data(), jac_n.data())) {
    throw std::runtime_error("compare_jacobians: the numeric cost failed to evaluate");
  }
  MultiBlockJacobianComparison out;
  std::vector<double> all_a;
  std::vector<double> all_n;
  all_a.reserve(total);
  all_n.reserve(total);
  for (std::size_t b = 0; b < sizes.size(); ++b) {
    out.blocks.push_back(compare_values(ja[b].data(), jn[b].data(), ja[b].size(), ra, rn));
    all_a.insert(all_a.end(), ja[b].begin(), ja[b].end());
    all_n.insert(all_n.end(), jn[b].begin(), jn[b].end());
  }
  out.overall = compare_values(all_a.data(), all_n.data(), all_a.size(), ra, rn);
  return out;
}

JacobianComparison compare_jacobians(const ceres::CostFunction& analytic,
                                     const ceres::CostFunction& numeric,
                                     const std::vector<double>& params) {
  if (analytic.parameter_block_sizes().size() != 1) {
    throw std::runtime_error("compare_jacobians: the cost functions differ in shape");
  }
  return compare_block_jacobians(analytic, numeric, {params}).overall;
}

}  // namespace rdh::optim
