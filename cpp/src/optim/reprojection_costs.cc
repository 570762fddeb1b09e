#include "rdh/optim/reprojection.h"

namespace rdh::optim {

ceres::CostFunction* make_mono_cost(const Eigen::Vector3d& p_w, const Eigen::Vector2d& uv,
                                    const Pinhole& cam, double sigma) {
  return new ceres::AutoDiffCostFunction<MonoReprojection, 2, 6>(
      new MonoReprojection(p_w, uv, cam, sigma));
}

ceres::CostFunction* make_stereo_cost(const Eigen::Vector3d& p_w, const Eigen::Vector3d& uvr,
                                      const Pinhole& cam, double bf, double sigma,
                                      double disparity_weight) {
  return new ceres::AutoDiffCostFunction<StereoReprojection, 3, 6>(
      new StereoReprojection(p_w, uvr, cam, bf, sigma, disparity_weight));
}

ceres::CostFunction* make_mono_cost_numeric(const Eigen::Vector3d& p_w, const Eigen::Vector2d& uv,
                                            const Pinhole& cam, double sigma) {
  return new ceres::NumericDiffCostFunction<MonoReprojection, ceres::CENTRAL, 2, 6>(
      new MonoReprojection(p_w, uv, cam, sigma));
}

ceres::CostFunction* make_stereo_cost_numeric(const Eigen::Vector3d& p_w,
                                              const Eigen::Vector3d& uvr, const Pinhole& cam,
                                              double bf, double sigma, double disparity_weight) {
  return new ceres::NumericDiffCostFunction<StereoReprojection, ceres::CENTRAL, 3, 6>(
      new StereoReprojection(p_w, uvr, cam, bf, sigma, disparity_weight));
}

}  // namespace rdh::optim
