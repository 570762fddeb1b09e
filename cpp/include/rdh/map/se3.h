// Rigid transforms of the SLAM core: Eigen isometries (T_c_w maps world points into the camera)
// and their conversion to the optimisers' 6-vectors [angle-axis, translation].
#pragma once

#include "rdh/optim/pose_optimizer.h"

#include <Eigen/Geometry>

namespace rdh::map {

using Isometry = Eigen::Isometry3d;

/// T as [angle-axis (3), translation (3)].
optim::PoseVector to_pose_vector(const Isometry& t);

/// The isometry of a [angle-axis, translation] vector.
Isometry from_pose_vector(const optim::PoseVector& v);

}  // namespace rdh::map
