// Derivative check of Ceres cost functions: the AutoDiff Jacobians against central differences
// of the same functor, at a given parameter vector.
#pragma once

#include <ceres/ceres.h>

#include <vector>

namespace rdh::optim {

/// Result of comparing two cost functions' residuals and Jacobians.
struct JacobianComparison {
  /// Largest |J_a - J_n| over all entries.
  double max_abs_error = 0.0;
  /// ||J_a - J_n||_F / max(||J_a||_F, 1e-12).
  double relative_error = 0.0;
  /// Largest |r_a - r_n| (both must evaluate the same residual).
  double residual_difference = 0.0;
};

/// Evaluate both single-block cost functions at `params` and compare. Throws std::runtime_error
/// when either evaluation fails or their shapes differ.
JacobianComparison compare_jacobians(const ceres::CostFunction& analytic,
                                     const ceres::CostFunction& numeric,
                                     const std::vector<double>& params);

/// Comparison of a cost with several parameter blocks: one entry per block (each block's
/// Jacobian compared on its own, so a small block is not drowned by a large one) and all blocks
/// together.
struct MultiBlockJacobianComparison {
  std::vector<JacobianComparison> blocks;
  JacobianComparison overall;
};

/// Evaluate both cost functions at the parameter blocks `params` (one vector per block, sizes as
/// the costs declare) and compare every block's Jacobian. Throws std::runtime_error when either
/// evaluation fails or the shapes differ.
MultiBlockJacobianComparison compare_block_jacobians(
    const ceres::CostFunction& analytic, const ceres::CostFunction& numeric,
    const std::vector<std::vector<double>>& params);

}  // namespace rdh::optim
