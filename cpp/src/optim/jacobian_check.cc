#include "rdh/optim/jacobian_check.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rdh::optim {

JacobianComparison compare_jacobians(const ceres::CostFunction& analytic,
                                     const ceres::CostFunction& numeric,
                                     const std::vector<double>& params) {
  if (analytic.parameter_block_sizes().size() != 1 ||
      numeric.parameter_block_sizes() != analytic.parameter_block_sizes() ||
      numeric.num_residuals() != analytic.num_residuals()) {
    throw std::runtime_error("compare_jacobians: the cost functions differ in shape");
  }
  const int n = analytic.parameter_block_sizes()[0];
  const int m = analytic.num_residuals();
  if (static_cast<int>(params.size()) != n) {
    throw std::runtime_error("compare_jacobians: expected " + std::to_string(n) +
                             " parameters, got " + std::to_string(params.size()));
  }
  std::vector<double> ra(static_cast<std::size_t>(m));
  std::vector<double> rn(static_cast<std::size_t>(m));
  std::vector<double> ja(static_cast<std::size_t>(m * n));
  std::vector<double> jn(static_cast<std::size_t>(m * n));
  const double* blocks[] = {params.data()};
  double* jac_a[] = {ja.data()};
  double* jac_n[] = {jn.data()};
  if (!analytic.Evaluate(blocks, ra.data(), jac_a)) {
    throw std::runtime_error("compare_jacobians: the AutoDiff cost failed to evaluate");
  }
  if (!numeric.Evaluate(blocks, rn.data(), jac_n)) {
    throw std::runtime_error("compare_jacobians: the numeric cost failed to evaluate");
  }
  JacobianComparison c;
  double diff2 = 0.0;
  double norm2 = 0.0;
  for (std::size_t i = 0; i < ja.size(); ++i) {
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

}  // namespace rdh::optim
