// Conversions between the bridge's shared structs (src/ffi.rs) and the backend's own types,
// shared by the adapters. Private to cpp/src/ffi; include after "rdhslam/src/ffi.rs.h".
#pragma once

#include "rdh/optim/pose_optimizer.h"
#include "rdh/orb/types.h"
#include "rdh/slam/settings.h"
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

inline rdh::slam::SlamSettings to_settings(const SlamSettings& s) {
  rdh::slam::SlamSettings out;
  out.camera.fx = s.camera.fx;
  out.camera.fy = s.camera.fy;
  out.camera.cx = s.camera.cx;
  out.camera.cy = s.camera.cy;
  out.camera.width = s.width;
  out.camera.height = s.height;
  out.camera.bf = s.bf;
  out.camera.disparity_weight = s.disparity_weight;
  out.camera.min_depth = s.min_depth;
  out.camera.max_depth = s.max_depth;
  out.close_depth = s.close_depth;
  out.orb = to_orb_settings(s.orb);
  out.min_init_points = s.min_init_points;
  out.relocalisation_frames = s.relocalisation_frames;
  out.max_frames_between_keyframes = s.max_frames_between_keyframes;
  out.min_frames_between_keyframes = s.min_frames_between_keyframes;
  out.brute_force_ratio = s.brute_force_ratio;
  out.min_distance_rejection = s.min_distance_rejection;
  out.local_bundle_adjustment = s.local_bundle_adjustment;
  out.keyframe_culling = s.keyframe_culling;
  out.triangulation = s.triangulation;
  out.geometric_check = s.geometric_check;
  out.deterministic = s.deterministic;
  out.mapping_delay_frames = s.mapping_delay_frames;
  out.ba_window_keyframes = s.ba_window_keyframes;
  out.ba_fixed_keyframes = s.ba_fixed_keyframes;
  return out;
}

/// A pose-optimisation observation of the bridge in the optimiser's type.
inline rdh::optim::PoseObservation to_observation(const PoseObservation& o) {
  rdh::optim::PoseObservation out;
  out.point_in_world = {o.point_in_world[0], o.point_in_world[1], o.point_in_world[2]};
  out.pixel = {o.u, o.v};
  out.stereo = o.stereo;
  out.u_right = o.u_right;
  out.sigma = o.sigma;
  return out;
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

}  // namespace rdh::ffi
