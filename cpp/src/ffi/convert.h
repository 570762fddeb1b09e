// Conversions between the bridge's shared structs (src/ffi.rs) and the backend's own types,
// shared by the adapters. Private to cpp/src/ffi; include after "rdhslam/src/ffi.rs.h".
#pragma once

#include "rdh/optim/jacobian_check.h"
#include "rdh/optim/pose_optimizer.h"
#include "rdh/orb/types.h"
#include "rdhslam/src/ffi.rs.h"

namespace rdh::ffi {

inline rdh::orb::OrbSettings to_orb_settings(const OrbSettings& settings) {
  rdh::orb::OrbSettings s;
  s.n_features = settings.n_features;
  s.scale_factor = settings.scale_factor;
  s.n_levels = settings.n_levels;
  s.ini_fast_threshold = settings.ini_fast_threshold;
  s.min_fast_threshold = settings.min_fast_threshold;
  s.cell_size = settings.cell_size;
  return s;
}

inline rdh::optim::Pinhole to_pinhole(const PinholeParams& c) { return {c.fx, c.fy, c.cx, c.cy}; }

inline rdh::optim::PoseVector to_pose(const PoseVector& p) {
  return {p.angle_axis[0],  p.angle_axis[1],  p.angle_axis[2],
          p.translation[0], p.translation[1], p.translation[2]};
}

inline PoseVector from_pose(const rdh::optim::PoseVector& p) {
  PoseVector out;
  out.angle_axis = {p[0], p[1], p[2]};
  out.translation = {p[3], p[4], p[5]};
  return out;
}

/// One block's derivative check; `residuals` is the cost's residual count.
inline JacobianCheck to_check(const rdh::optim::JacobianComparison& c, int residuals) {
  JacobianCheck out;
  out.max_abs_error = c.max_abs_error;
  out.relative_error = c.relative_error;
  out.residual_difference = c.residual_difference;
  out.residuals = static_cast<std::size_t>(residuals);
  return out;
}

}  // namespace rdh::ffi
