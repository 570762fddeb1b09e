// Local bundle adjustment of local mapping: gathers a bounded window from the map, hands plain
// structs to rdh::optim::bundle_adjust, writes the result back and drops outlier observations.
//
// The window is the new keyframe and its strongest covisible keyframes (at most
// SlamSettings::ba_window_keyframes in all); the fixed keyframes are those outside it that
// observe its points, the ba_fixed_keyframes with the most such observations. Observations from
// keyframes in neither set are left out of the problem (not out of the map). Without the caps a
// revisited place makes every keyframe that ever saw it part of the window, and the cost of one
// adjustment grows with the map instead of with the view.
//
// In threaded mode the solve runs without the map lock (tracking goes on meanwhile) and stops
// early when a new keyframe arrives; the result is written back under the lock unless a loop
// correction moved the map in between. Deterministic mode solves the same problem under the
// lock, never interrupted: the same algorithm on a different schedule.
#include "rdh/mapping/local_mapping.h"

#include "rdh/map/ba_problem.h"
#include "rdh/optim/bundle_adjustment.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <map>
#include <stdexcept>
#include <utility>

namespace rdh::mapping {
namespace {

std::size_t bound(int setting) {
  return setting > 0 ? static_cast<std::size_t>(setting) : std::numeric_limits<std::size_t>::max();
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

LocalBaProblem LocalMapping::gather_local_ba(map::Id keyframe) const {
  LocalBaProblem p;
  const map::Id first = map_.keyframes().begin()->first;
  std::vector<map::Id> window = {keyframe};
  for (map::Id id : map_.best_covisibles(keyframe, bound(settings_.ba_window_keyframes) - 1)) {
    window.push_back(id);
  }
  std::map<map::Id, std::size_t> pose_index;
  for (map::Id id : window) {
    pose_index[id] = p.poses.size();
    p.keyframes.push_back(id);
    const map::KeyFrame& kf = *map_.keyframe(id);
    // A map's first keyframe holds the gauge, as the first keyframe does for the first map.
    p.poses.push_back(map::ba_pose(kf, id == first || kf.anchors_map));
  }
  std::map<map::Id, std::size_t> point_index;
  for (map::Id id : window) {
    for (map::Id pid : map_.keyframe(id)->points) {
      const map::MapPoint* mp = map_.point(pid);
      // Unverified points (geometric check) may lie on people: they must not move the poses.
      if (mp == nullptr || mp->unverified || point_index.count(pid) != 0) continue;
      point_index[pid] = p.points.size();
      p.points.push_back(pid);
      p.positions.push_back(mp->position);
    }
  }
  // Keyframes outside the window that see its points, by how many observations they add.
  std::map<map::Id, int> outside;
  for (map::Id pid : p.points) {
    for (const auto& [kf_id, index] : map_.point(pid)->observations) {
      if (pose_index.count(kf_id) != 0) continue;
      const map::KeyFrame* kf = map_.keyframe(kf_id);
      if (kf != nullptr && !kf->bad) ++outside[kf_id];
    }
  }
  std::vector<std::pair<int, map::Id>> ranked;
  for (const auto& [id, n] : outside) ranked.emplace_back(-n, id);
  std::sort(ranked.begin(), ranked.end());
  const std::size_t max_fixed = bound(settings_.ba_fixed_keyframes);
  if (ranked.size() > max_fixed) ranked.resize(max_fixed);
  for (const auto& [neg_n, id] : ranked) {
    pose_index[id] = p.poses.size();
    p.keyframes.push_back(id);
    p.poses.push_back(map::ba_pose(*map_.keyframe(id), true));
  }
  p.n_window = window.size();
  p.n_fixed = ranked.size();
  for (std::size_t k = 0; k < p.points.size(); ++k) {
    for (const auto& [kf_id, index] : map_.point(p.points[k])->observations) {
      const auto it = pose_index.find(kf_id);
      if (it == pose_index.end()) continue;
      p.observations.push_back(map::ba_observation(*map_.keyframe(kf_id), index, it->second, k));
      p.observation_ids.emplace_back(p.points[k], kf_id);
    }
  }
  return p;
}

void LocalMapping::local_bundle_adjustment(map::Id keyframe, std::unique_lock<std::mutex>* lock) {
  const auto t0 = std::chrono::steady_clock::now();
  LocalBaRecord record;
  record.keyframe = keyframe;
  if (const map::KeyFrame* kf = map_.keyframe(keyframe)) record.frame_index = kf->frame_index;
  const LocalBaProblem p = gather_local_ba(keyframe);
  record.window = static_cast<int>(p.n_window);
  record.fixed = static_cast<int>(p.n_fixed);
  record.points = static_cast<int>(p.points.size());
  record.observations = static_cast<int>(p.observations.size());
  const bool any_free =
      std::any_of(p.poses.begin(), p.poses.end(), [](const optim::BaPose& b) { return !b.fixed; });
  if (!any_free || p.observations.size() < 10) return;
  optim::BaSettings s;
  s.bf = settings_.camera.bf;
  s.disparity_weight = settings_.camera.disparity_weight;
  // One thread in both modes: in the threaded one local mapping runs beside the tracker, and a
  // solve on every core would take the tracker's (ORB-SLAM2 also gives each stage one thread).
  s.single_thread = true;
  s.abort = abort_;
  const auto& c = settings_.camera;
  const std::uint64_t epoch = map_.pose_epoch();
  optim::BaResult r;
  bool failed = false;
  {
    // Ceres works on copies: the map may change while the lock is released.
    if (lock != nullptr) lock->unlock();
    try {
      r = optim::bundle_adjust(p.poses, p.positions, p.observations, c, s);
    } catch (const std::runtime_error&) {
      failed = true;
    }
    if (lock != nullptr) lock->lock();
  }
  record.aborted = abort_ != nullptr && abort_->load();
  record.ms = ms_since(t0);
  if (failed) {
    // Ceres could not solve this window: keep the map as it is and go on.
    ++stats_.bundle_adjustment_failures;
    ba_records_.push_back(record);
    return;
  }
  if (map_.pose_epoch() != epoch) {
    // A loop correction moved the map while the window was solved: its poses are stale.
    record.discarded = true;
    ba_records_.push_back(record);
    return;
  }
  ++stats_.bundle_adjustments;
  for (std::size_t k = 0; k < p.keyframes.size(); ++k) {
    if (p.poses[k].fixed) continue;
    map::KeyFrame* kf = map_.keyframe(p.keyframes[k]);
    if (kf == nullptr || kf->bad) continue;
    kf->cam_from_world = map::from_pose_vector(r.cam_from_world[k]);
  }
  for (std::size_t k = 0; k < p.points.size(); ++k) {
    if (map::MapPoint* mp = map_.point(p.points[k])) mp->position = r.points_in_world[k];
  }
  for (std::size_t k = 0; k < p.observations.size(); ++k) {
    if (r.inliers[k]) continue;
    const auto& [pid, kf_id] = p.observation_ids[k];
    const map::MapPoint* mp = map_.point(pid);
    if (mp == nullptr || mp->observations.count(kf_id) == 0) continue;
    map_.erase_observation(pid, kf_id);
    ++stats_.ba_outliers_removed;
  }
  for (map::Id pid : p.points) {
    if (map_.point(pid) != nullptr) map_.update_normal_and_depth(pid);
  }
  record.ms = ms_since(t0);
  stats_.ms_bundle_adjustment += record.ms;
  ba_records_.push_back(record);
}

}  // namespace rdh::mapping
