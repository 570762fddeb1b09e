#include "rdh/mapping/local_mapping.h"

#include "rdh/mapping/triangulation.h"
#include "rdh/tracking/projection_search.h"

#include <algorithm>
#include <set>

namespace rdh::mapping {
namespace {

constexpr double kFuseRadius = 3.0;
constexpr double kMinFoundRatio = 0.25;

}  // namespace

LocalMapping::LocalMapping(const slam::SlamSettings& settings, map::Map& map)
    : settings_(settings), map_(map) {
  slam::validate(settings_);
}

void LocalMapping::process(map::Id keyframe, std::unique_lock<std::mutex>* lock) {
  insert_keyframe(keyframe);
  cull_recent_points(keyframe);
  if (settings_.triangulation) create_points_by_matching(keyframe);
  fuse_with_neighbours(keyframe);
  if (waiting_ && waiting_()) {
    ++stats_.keyframes_hurried;
  } else if (settings_.local_bundle_adjustment) {
    local_bundle_adjustment(keyframe, lock);
  }
  if (settings_.keyframe_culling) cull_keyframes(keyframe);
  ++stats_.keyframes_processed;
}

void LocalMapping::insert_keyframe(map::Id keyframe) {
  map::KeyFrame* kf = map_.keyframe(keyframe);
  if (kf == nullptr) return;
  for (std::size_t i = 0; i < kf->points.size(); ++i) {
    const map::Id pid = kf->points[i];
    map::MapPoint* mp = map_.point(pid);
    if (mp == nullptr) {
      kf->points[i] = map::kNone;
      continue;
    }
    auto obs = mp->observations.find(keyframe);
    if (obs == mp->observations.end()) {
      map_.add_observation(pid, keyframe, i);
      map_.update_normal_and_depth(pid);
      map_.update_descriptor(pid);
    } else if (obs->second != i) {
      // Two keypoints matched one point: the first keeps it.
      kf->points[i] = map::kNone;
    } else if (mp->first_keyframe == keyframe) {
      recent_points_.push_back(pid);
    }
  }
  map_.update_connections(keyframe);
}

void LocalMapping::cull_recent_points(map::Id keyframe) {
  std::vector<map::Id> kept;
  for (map::Id pid : recent_points_) {
    map::MapPoint* mp = map_.point(pid);
    if (mp == nullptr) continue;
    const long age = keyframe - mp->first_keyframe;
    if (mp->found_ratio() < kMinFoundRatio || (age >= 2 && mp->observations.size() < 2)) {
      map_.erase_point(pid);
      ++stats_.points_culled;
    } else if (age < 3) {
      kept.push_back(pid);
    }
  }
  recent_points_ = std::move(kept);
}

void LocalMapping::create_points_by_matching(map::Id keyframe) {
  const TriangulationResult r = triangulate_new_points(map_, keyframe, TriangulationSettings{});
  stats_.points_triangulated += r.triangulated;
  stats_.points_from_matched_depth += r.from_depth;
  recent_points_.insert(recent_points_.end(), r.created.begin(), r.created.end());
}

void LocalMapping::fuse_with_neighbours(map::Id keyframe) {
  std::vector<map::Id> targets;
  std::set<map::Id> seen = {keyframe};
  for (map::Id n : map_.best_covisibles(keyframe, 10)) {
    if (seen.insert(n).second) targets.push_back(n);
    for (map::Id n2 : map_.best_covisibles(n, 5)) {
      if (seen.insert(n2).second) targets.push_back(n2);
    }
  }
  std::vector<map::Id> own;
  for (map::Id pid : map_.keyframe(keyframe)->points) {
    if (map_.point(pid) != nullptr) own.push_back(pid);
  }
  for (map::Id t : targets) {
    stats_.points_fused += tracking::fuse_points(map_, t, own, kFuseRadius);
  }
  std::vector<map::Id> candidates;
  std::set<map::Id> added;
  for (map::Id t : targets) {
    for (map::Id pid : map_.keyframe(t)->points) {
      const map::MapPoint* mp = map_.point(pid);
      if (mp == nullptr || mp->observations.count(keyframe) != 0) continue;
      if (added.insert(pid).second) candidates.push_back(pid);
    }
  }
  stats_.points_fused += tracking::fuse_points(map_, keyframe, candidates, kFuseRadius);
  for (map::Id pid : map_.keyframe(keyframe)->points) {
    if (map_.point(pid) == nullptr) continue;
    map_.update_descriptor(pid);
    map_.update_normal_and_depth(pid);
  }
  map_.update_connections(keyframe);
}

void LocalMapping::cull_keyframes(map::Id keyframe) {
  for (map::Id id : map_.best_covisibles(keyframe, 0)) {
    const map::KeyFrame* kf = map_.keyframe(id);
    // A map's first keyframe stays: it anchors its map, or links it to the map before a gap.
    if (kf == nullptr || kf->bad || kf->bridges_gap || kf->anchors_map ||
        id == map_.keyframes().begin()->first) {
      continue;
    }
    int n_points = 0;
    int redundant = 0;
    for (std::size_t i = 0; i < kf->points.size(); ++i) {
      const map::MapPoint* mp = map_.point(kf->points[i]);
      const double d = kf->features.depth[i];
      if (mp == nullptr || !(d > 0 && d < settings_.close_depth)) continue;
      ++n_points;
      if (mp->observations.size() <= 3) continue;
      const int level = kf->features.keys[i].level;
      int observers = 0;
      for (const auto& [other, index] : mp->observations) {
        if (other == id) continue;
        const map::KeyFrame* o = map_.keyframe(other);
        if (o == nullptr || o->bad) continue;
        if (o->features.keys[index].level <= level + 1) ++observers;
        if (observers >= 3) break;
      }
      if (observers >= 3) ++redundant;
    }
    if (n_points > 0 && redundant > 0.9 * n_points) {
      map_.cull_keyframe(id);
      ++stats_.keyframes_culled;
    }
  }
}

}  // namespace rdh::mapping
