// Steps 3 and 4 of loop closing: move the keyframe's neighbourhood onto the loop, fuse the
// duplicated points, and spread the correction over the map with the essential graph (see
// rdh/loop/loop_closing.h).
#include "rdh/loop/loop_closing.h"
#include "rdh/loop/pose_graph.h"
#include "rdh/tracking/projection_search.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>
#include <vector>

namespace rdh::loop {
namespace {

constexpr double kFuseRadius = 4.0;
/// Covisibility edges of the essential graph (ORB-SLAM2: 100 shared points).
constexpr int kEssentialCovisibility = 100;
/// Weight of a spanning-tree edge across a lost stretch (its relative pose is the motion
/// model's guess): against the unit weight of the edges on either side, the loop's correction
/// goes into the gap and the maps on both sides keep their shape.
constexpr double kGapEdgeWeight = 0.01;

}  // namespace

void LoopClosing::correct_loop(map::Id keyframe, const LoopMatch& match, LoopEvent& event) {
  map_.bump_pose_epoch();
  const auto t0 = std::chrono::steady_clock::now();
  map::KeyFrame* kf = map_.keyframe(keyframe);
  const long own_map = kf->map_id;
  const long loop_map = map_.keyframe(match.loop_keyframe)->map_id;
  const map::Isometry old_pose = kf->cam_from_world;
  const map::Isometry& new_pose = match.cam_from_world;
  const map::Isometry delta = old_pose * new_pose.inverse();
  event.correction_m = delta.translation().norm();
  event.correction_deg = Eigen::AngleAxisd(delta.rotation()).angle() * 180.0 / M_PI;

  // The keyframe and its covisible keyframes move rigidly with it, their points with them.
  std::vector<map::Id> group = {keyframe};
  for (map::Id id : map_.best_covisibles(keyframe, 0)) group.push_back(id);
  std::map<map::Id, map::Isometry> uncorrected;
  std::map<map::Id, map::Isometry> corrected;
  for (map::Id id : group) {
    const map::Isometry t = map_.keyframe(id)->cam_from_world;
    uncorrected[id] = t;
    corrected[id] = t * old_pose.inverse() * new_pose;
  }
  std::set<map::Id> moved;
  for (map::Id id : group) {
    for (map::Id pid : map_.keyframe(id)->points) {
      map::MapPoint* mp = map_.point(pid);
      if (mp == nullptr || !moved.insert(pid).second) continue;
      mp->position = corrected[id].inverse() * (uncorrected[id] * mp->position);
    }
  }
  for (map::Id id : group) map_.keyframe(id)->cam_from_world = corrected[id];
  for (map::Id pid : moved) map_.update_normal_and_depth(pid);

  // Fuse: the matched loop-side points replace the keyframe's own duplicates.
  int fused = 0;
  for (std::size_t i = 0; i < match.points.size(); ++i) {
    const map::Id loop_point = match.points[i];
    if (map_.point(loop_point) == nullptr) continue;
    const map::Id own = map_.keyframe(keyframe)->points[i];
    if (own != map::kNone && map_.point(own) != nullptr) {
      if (own == loop_point) continue;
      map_.replace_point(own, loop_point);
    } else if (map_.point(loop_point)->observations.count(keyframe) == 0) {
      map_.add_observation(loop_point, keyframe, i);
    } else {
      continue;
    }
    ++fused;
  }
  // ... and the loop side's points projected into the moved keyframes.
  std::vector<map::Id> loop_points;
  {
    std::set<map::Id> seen;
    std::vector<map::Id> loop_group = {match.loop_keyframe};
    for (map::Id id : map_.best_covisibles(match.loop_keyframe, 0)) loop_group.push_back(id);
    for (map::Id id : loop_group) {
      for (map::Id pid : map_.keyframe(id)->points) {
        if (pid != map::kNone && map_.point(pid) != nullptr && seen.insert(pid).second) {
          loop_points.push_back(pid);
        }
      }
    }
  }
  for (map::Id id : group) fused += tracking::fuse_points(map_, id, loop_points, kFuseRadius);
  event.points_fused = fused;

  // New covisibility across the loop: the loop edges.
  std::map<map::Id, std::set<map::Id>> loop_connections;
  for (map::Id id : group) {
    map::KeyFrame* g = map_.keyframe(id);
    if (g == nullptr || g->bad) continue;
    std::set<map::Id> before;
    for (const auto& [other, w] : g->connections) before.insert(other);
    map_.update_connections(id);
    for (const auto& [other, w] : g->connections) {
      if (before.count(other) == 0 && corrected.count(other) == 0) {
        loop_connections[id].insert(other);
        ++event.loop_edges;
      }
    }
  }
  loop_connections[keyframe].insert(match.loop_keyframe);
  loop_edges_.emplace_back(keyframe, match.loop_keyframe);
  optimise_essential_graph(match.loop_keyframe, uncorrected, loop_connections, event);
  if (own_map != loop_map) merge_maps(std::min(own_map, loop_map), std::max(own_map, loop_map));
  event.merged_maps = own_map != loop_map;
  event.ms_correction =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void LoopClosing::optimise_essential_graph(
    map::Id loop_keyframe, const std::map<map::Id, map::Isometry>& uncorrected,
    const std::map<map::Id, std::set<map::Id>>& loop_connections, LoopEvent& event) {
  std::vector<map::Id> ids;
  std::map<map::Id, std::size_t> index;
  std::vector<map::Isometry> poses;
  std::vector<map::Isometry> measured;  // the poses the graph's relative measurements use
  std::vector<bool> fixed;
  for (const auto& [id, kf] : map_.keyframes()) {
    if (kf.bad) continue;
    index[id] = ids.size();
    ids.push_back(id);
    poses.push_back(kf.cam_from_world);
    const auto u = uncorrected.find(id);
    measured.push_back(u == uncorrected.end() ? kf.cam_from_world : u->second);
    fixed.push_back(id == loop_keyframe);
  }
  std::set<std::pair<std::size_t, std::size_t>> added;
  std::vector<PoseGraphEdge> edges;
  const auto add = [&](map::Id a, map::Id b, bool use_current, double weight) {
    const auto ia = index.find(a);
    const auto ib = index.find(b);
    if (ia == index.end() || ib == index.end() || a == b) return;
    const auto key = std::minmax(ia->second, ib->second);
    if (!added.insert(key).second) return;
    PoseGraphEdge e;
    e.i = ia->second;
    e.j = ib->second;
    const auto& src = use_current ? poses : measured;
    e.i_from_j = src[e.i] * src[e.j].inverse();
    e.weight = weight;
    edges.push_back(e);
  };
  // Loop edges first: across the loop the corrected poses are the measurement.
  for (const auto& [a, others] : loop_connections) {
    for (map::Id b : others) add(a, b, true, 1.0);
  }
  for (const auto& [a, b] : loop_edges_) add(a, b, false, 1.0);
  for (map::Id id : ids) {
    const map::KeyFrame* kf = map_.keyframe(id);
    add(id, kf->parent, false, kf->bridges_gap ? kGapEdgeWeight : 1.0);
    for (const auto& [other, weight] : kf->connections) {
      if (weight >= kEssentialCovisibility) add(id, other, false, 1.0);
    }
  }
  event.graph_keyframes = static_cast<int>(ids.size());
  event.graph_edges = static_cast<int>(edges.size());
  std::vector<map::Isometry> before = poses;
  PoseGraphSettings ps;
  ps.deterministic = settings_.deterministic;
  optimise_pose_graph(poses, fixed, edges, ps);
  for (std::size_t k = 0; k < ids.size(); ++k) map_.keyframe(ids[k])->cam_from_world = poses[k];
  // Every point follows its reference keyframe (or its first good observer).
  std::vector<map::Id> point_ids;
  for (const auto& [pid, mp] : map_.points()) point_ids.push_back(pid);
  for (map::Id pid : point_ids) {
    map::MapPoint* mp = map_.point(pid);
    map::Id ref = mp->reference_keyframe;
    if (index.count(ref) == 0) {
      ref = map::kNone;
      for (const auto& [kf_id, unused] : mp->observations) {
        if (index.count(kf_id) != 0) {
          ref = kf_id;
          break;
        }
      }
    }
    if (ref == map::kNone) continue;
    const std::size_t k = index[ref];
    mp->position = poses[k].inverse() * (before[k] * mp->position);
    map_.update_normal_and_depth(pid);
  }
}

void LoopClosing::merge_maps(long kept, long merged) {
  std::vector<map::Id> ids;
  for (const auto& [id, kf] : map_.keyframes()) ids.push_back(id);
  for (map::Id id : ids) {
    map::KeyFrame* kf = map_.keyframe(id);
    if (kf->map_id != merged) continue;
    kf->map_id = kept;
    // The kept map's first keyframe holds the gauge of both now.
    kf->anchors_map = false;
  }
  // A gap whose two sides are now one map is no longer a guess: the essential graph has just
  // placed both sides.
  for (map::Id id : ids) {
    map::KeyFrame* kf = map_.keyframe(id);
    const map::KeyFrame* parent = map_.keyframe(kf->parent);
    if (kf->bridges_gap && parent != nullptr && parent->map_id == kf->map_id) {
      kf->bridges_gap = false;
    }
  }
}

}  // namespace rdh::loop
