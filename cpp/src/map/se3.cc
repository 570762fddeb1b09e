#include "rdh/map/se3.h"

#include <ceres/rotation.h>

namespace rdh::map {

optim::PoseVector to_pose_vector(const Isometry& t) {
  // Ceres takes column-major rotation matrices, as Eigen stores them.
  const Eigen::Matrix3d r = t.rotation();
  optim::PoseVector v{};
  ceres::RotationMatrixToAngleAxis(r.data(), v.data());
  v[3] = t.translation().x();
  v[4] = t.translation().y();
  v[5] = t.translation().z();
  return v;
}

Isometry from_pose_vector(const optim::PoseVector& v) {
  Eigen::Matrix3d r;
  ceres::AngleAxisToRotationMatrix(v.data(), r.data());
  Isometry t = Isometry::Identity();
  t.linear() = r;
  t.translation() = Eigen::Vector3d(v[3], v[4], v[5]);
  return t;
}

}  // namespace rdh::map
