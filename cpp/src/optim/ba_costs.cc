#include "rdh/optim/ba_costs.h"

namespace rdh::optim {

ceres::CostFunction* make_ba_mono_cost(const Eigen::Vector2d& uv, const Pinhole& cam,
                                       double sigma) {
  return new ceres::AutoDiffCostFunction<MonoPointReprojection, 2, 6, 3>(
      new MonoPointReprojection(uv, cam, sigma));
}

ceres::CostFunction* make_ba_stereo_cost(const Eigen::Vector3d& uvr, const Pinhole& cam, double bf,
                                         double sigma, double disparity_weight) {
  return new ceres::AutoDiffCostFunction<StereoPointReprojection, 3, 6, 3>(
      new StereoPointReprojection(uvr, cam, bf, sigma, disparity_weight));
}

ceres::CostFunction* make_ba_mono_cost_numeric(const Eigen::Vector2d& uv, const Pinhole& cam,
                                               double sigma) {
  return new ceres::NumericDiffCostFunction<MonoPointReprojection, ceres::CENTRAL, 2, 6, 3>(
      new MonoPointReprojection(uv, cam, sigma));
}

ceres::CostFunction* make_ba_stereo_cost_numeric(const Eigen::Vector3d& uvr, const Pinhole& cam,
                                                 double bf, double sigma, double disparity_weight) {
  return new ceres::NumericDiffCostFunction<StereoPointReprojection, ceres::CENTRAL, 3, 6, 3>(
      new StereoPointReprojection(uvr, cam, bf, sigma, disparity_weight));
}

}  // namespace rdh::optim
