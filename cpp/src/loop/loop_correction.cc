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
#include <optional>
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
/// A gap's chained pose is trusted only when the loop shows it was nearly right: the correction
/// at the loop is at most this share of the camera path since the loop keyframe, and at most
/// this angle. A chain across a jump (a kidnapped camera) is metres and tens of degrees off.
constexpr double kTrustedCorrectionPerPath = 0.05;
constexpr double kTrustedCorrectionDeg = 15.0;
/// A trusted chain weighs as much as this many frames of tracking against the frames it guessed:
/// the motion model's error grows with the frames it extrapolates.
constexpr double kTrustedChainFrames = 3.0;

/// Length of the camera path from `from` to `to` through the keyframes made between them, at the
/// poses before the loop's correction.
double path_length(const map::Map& map, map::Id from, map::Id to,
                   const std::map<map::Id, map::Isometry>& uncorrected) {
  double length = 0.0;
  std::optional<Eigen::Vector3d> previous;
  for (auto it = map.keyframes().lower_bound(std::min(from, to));
       it != map.keyframes().end() && it->first <= std::max(from, to); ++it) {
    if (it->second.bad) continue;
    const auto u = uncorrected.find(it->first);
    const map::Isometry& pose = u == uncorrected.end() ? it->second.cam_from_world : u->second;
    const Eigen::Vector3d centre = pose.inverse().translation();
    if (previous) length += (centre - *previous).norm();
    previous = centre;
  }
  return length;
}

/// Weight of the spanning-tree edge from `kf` to its parent across a lost stretch.
double gap_edge_weight(const map::Map& map, const map::KeyFrame& kf, bool trusted) {
  const map::KeyFrame* parent = map.keyframe(kf.parent);
  if (!trusted || parent == nullptr) return kGapEdgeWeight;
  const double frames = static_cast<double>(std::max(1L, kf.frame_index - parent->frame_index));
  return std::clamp(kTrustedChainFrames / frames, kGapEdgeWeight, 1.0);
}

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
  const bool trust_gaps =
      own_map != loop_map &&
      event.correction_m <= kTrustedCorrectionPerPath *
                                path_length(map_, match.loop_keyframe, keyframe, uncorrected) &&
      event.correction_deg <= kTrustedCorrectionDeg;
  event.gap_trusted = trust_gaps;
  optimise_essential_graph(keyframe, match.loop_keyframe, uncorrected, loop_connections, trust_gaps,
                           event);
  if (own_map != loop_map) {
    // A trusted loop has placed every map it walked through, not only the two it joins.
    std::set<long> joined = {own_map, loop_map};
    if (trust_gaps) {
      for (auto it = map_.keyframes().upper_bound(std::min(keyframe, match.loop_keyframe));
           it != map_.keyframes().end() && it->first < std::max(keyframe, match.loop_keyframe);
           ++it) {
        if (!it->second.bad) joined.insert(it->second.map_id);
      }
    }
    for (long m : joined) {
      if (m != *joined.begin()) merge_maps(*joined.begin(), m);
    }
    event.maps_joined = static_cast<int>(joined.size()) - 1;
  }
  event.merged_maps = own_map != loop_map;
  event.ms_correction =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

void LoopClosing::optimise_essential_graph(
    map::Id current, map::Id loop_keyframe, const std::map<map::Id, map::Isometry>& uncorrected,
    const std::map<map::Id, std::set<map::Id>>& loop_connections, bool trust_gaps,
    LoopEvent& event) {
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
    // Only the gaps this loop walked across are judged by it.
    const bool on_loop =
        id > std::min(loop_keyframe, current) && id <= std::max(loop_keyframe, current);
    add(id, kf->parent, false,
        kf->bridges_gap ? gap_edge_weight(map_, *kf, trust_gaps && on_loop) : 1.0);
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
