#include "rdh/ffi/loop.h"

#include "convert.h"
#include "rdh/ffi/guard.h"
#include "rdh/ffi/system.h"
#include "rdh/loop/pose_graph.h"
#include "rdh/loop/se3_ransac.h"
#include "rdh/optim/jacobian_check.h"
#include "rdh/slam/system.h"
#include "rdhslam/src/ffi.rs.h"

#include <memory>
#include <stdexcept>
#include <vector>

namespace rdh::ffi {

void configure_loop_closing(SlamSystem& system, const LoopClosingSettings& settings) {
  guarded("configure_loop_closing", [&] {
    rdh::loop::LoopSettings s;
    s.enabled = settings.enabled;
    s.global_bundle_adjustment = settings.global_bundle_adjustment;
    s.min_consistency = settings.min_consistency;
    s.min_keyframes_between = settings.min_keyframes_between;
    s.min_bow_matches = settings.min_bow_matches;
    s.min_inliers = settings.min_inliers;
    system.core().loop_closing().configure(s);
  });
}

rust::Vec<LoopEventInfo> loop_events(const SlamSystem& system) {
  rust::Vec<LoopEventInfo> out;
  for (const auto& e : system.core().loop_closing().events()) {
    LoopEventInfo i;
    i.frame_index = e.frame_index;
    i.timestamp = e.timestamp;
    i.keyframe = e.keyframe;
    i.loop_keyframe = e.loop_keyframe;
    i.loop_frame_index = e.loop_frame_index;
    i.bow_matches = e.bow_matches;
    i.ransac_inliers = e.ransac_inliers;
    i.inliers = e.inliers;
    i.correction_m = e.correction_m;
    i.correction_deg = e.correction_deg;
    i.points_fused = e.points_fused;
    i.loop_edges = e.loop_edges;
    i.graph_keyframes = e.graph_keyframes;
    i.graph_edges = e.graph_edges;
    i.global_ba_done = e.global_ba_done;
    i.merged_maps = e.merged_maps;
    i.ms_correction = e.ms_correction;
    i.ms_global_ba = e.ms_global_ba;
    out.push_back(i);
  }
  return out;
}

LoopCounters loop_counters(const SlamSystem& system) {
  const auto s = system.core().loop_closing().stats();
  LoopCounters c;
  c.keyframes_checked = s.keyframes_checked;
  c.consistent_candidates = s.consistent_candidates;
  c.transform_rejected = s.transform_rejected;
  c.rejected_bow = s.rejected_bow;
  c.rejected_ransac = s.rejected_ransac;
  c.rejected_inliers = s.rejected_inliers;
  c.best_rejected_bow = s.best_rejected_bow;
  c.best_rejected_ransac = s.best_rejected_ransac;
  c.best_rejected_inliers = s.best_rejected_inliers;
  c.loops_closed = s.loops_closed;
  c.global_bas = s.global_bas;
  c.global_bas_interrupted = s.global_bas_interrupted;
  return c;
}

PoseGraphJacobianCheck check_pose_graph_jacobian(const PoseVector& pose_i, const PoseVector& pose_j,
                                                 const PoseVector& measured_i_from_j,
                                                 double weight) {
  return guarded("check_pose_graph_jacobian", [&] {
    if (!(weight > 0)) throw std::invalid_argument("check_pose_graph_jacobian: weight must be > 0");
    const auto m = rdh::map::from_pose_vector(to_pose(measured_i_from_j));
    std::unique_ptr<ceres::CostFunction> analytic(rdh::loop::make_relative_pose_cost(m, weight));
    std::unique_ptr<ceres::CostFunction> numeric(
        rdh::loop::make_relative_pose_cost_numeric(m, weight));
    const auto a = to_pose(pose_i);
    const auto b = to_pose(pose_j);
    const auto c = rdh::optim::compare_block_jacobians(
        *analytic, *numeric,
        {std::vector<double>(a.begin(), a.end()), std::vector<double>(b.begin(), b.end())});
    PoseGraphJacobianCheck out;
    out.pose_i = to_check(c.blocks.at(0), 6);
    out.pose_j = to_check(c.blocks.at(1), 6);
    return out;
  });
}

RigidFitResult fit_loop_transform(rust::Slice<const Vec3> in_camera,
                                  rust::Slice<const Vec3> in_world, const PinholeParams& camera,
                                  double bf) {
  return guarded("fit_loop_transform", [&] {
    if (in_camera.size() != in_world.size()) {
      throw std::invalid_argument("fit_loop_transform: point lists differ in length");
    }
    const auto cam = to_pinhole(camera);
    std::vector<rdh::loop::Correspondence3d> pairs;
    for (std::size_t i = 0; i < in_camera.size(); ++i) {
      rdh::loop::Correspondence3d c;
      c.in_camera = {in_camera[i].x, in_camera[i].y, in_camera[i].z};
      c.in_world = {in_world[i].x, in_world[i].y, in_world[i].z};
      if (!(c.in_camera.z() > 0)) {
        throw std::invalid_argument("fit_loop_transform: camera point " + std::to_string(i) +
                                    " is not in front of the camera");
      }
      const double u = cam.fx * c.in_camera.x() / c.in_camera.z() + cam.cx;
      const double v = cam.fy * c.in_camera.y() / c.in_camera.z() + cam.cy;
      c.uvr = {u, v, u - bf / c.in_camera.z()};
      pairs.push_back(c);
    }
    rdh::loop::Se3RansacSettings s;
    s.bf = bf;
    const auto r = rdh::loop::se3_ransac(pairs, cam, s);
    RigidFitResult out;
    out.found = r.found;
    out.n_inliers = static_cast<std::size_t>(r.n_inliers);
    out.cam_from_world = from_pose(rdh::map::to_pose_vector(r.cam_from_world));
    for (bool b : r.inliers) out.inliers.push_back(b);
    return out;
  });
}

}  // namespace rdh::ffi
