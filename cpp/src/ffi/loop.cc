#include "rdh/ffi/loop.h"

#include "convert.h"
#include "rdh/ffi/guard.h"
#include "rdh/ffi/system.h"
#include "rdh/slam/system.h"
#include "rdhslam/src/ffi.rs.h"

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
    i.gap_trusted = e.gap_trusted;
    i.maps_joined = e.maps_joined;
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

}  // namespace rdh::ffi
