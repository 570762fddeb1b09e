// Local bundle adjustment of local mapping: gathers the local window from the map, hands plain
// structs to rdh::optim::bundle_adjust, writes the result back and drops outlier observations.
#include "rdh/mapping/local_mapping.h"

#include "rdh/map/ba_problem.h"
#include "rdh/optim/bundle_adjustment.h"

#include <chrono>
#include <map>
#include <stdexcept>

namespace rdh::mapping {

void LocalMapping::local_bundle_adjustment(map::Id keyframe) {
  const auto t0 = std::chrono::steady_clock::now();
  const map::Id first = map_.keyframes().begin()->first;
  std::vector<map::Id> local = {keyframe};
  for (map::Id id : map_.best_covisibles(keyframe, 0)) local.push_back(id);
  std::map<map::Id, std::size_t> pose_index;
  std::vector<optim::BaPose> poses;
  std::size_t n_free = 0;
  for (map::Id id : local) {
    n_free += id == first ? 0 : 1;
    pose_index[id] = poses.size();
    poses.push_back(map::ba_pose(*map_.keyframe(id), id == first));
  }
  if (n_free == 0) return;
  std::map<map::Id, std::size_t> point_index;
  std::vector<map::Id> point_ids;
  std::vector<Eigen::Vector3d> points;
  for (map::Id id : local) {
    for (map::Id pid : map_.keyframe(id)->points) {
      const map::MapPoint* mp = map_.point(pid);
      // Unverified points (geometric check) may lie on people: they must not move the poses.
      if (mp == nullptr || mp->unverified || point_index.count(pid) != 0) continue;
      point_index[pid] = points.size();
      point_ids.push_back(pid);
      points.push_back(mp->position);
    }
  }
  std::vector<optim::BaObservation> observations;
  std::vector<std::pair<map::Id, map::Id>> observation_ids;  // (point, keyframe)
  for (std::size_t k = 0; k < point_ids.size(); ++k) {
    for (const auto& [kf_id, index] : map_.point(point_ids[k])->observations) {
      const map::KeyFrame* kf = map_.keyframe(kf_id);
      if (kf == nullptr || kf->bad) continue;
      auto it = pose_index.find(kf_id);
      if (it == pose_index.end()) {
        // A keyframe that sees local points but is not local holds the gauge.
        it = pose_index.emplace(kf_id, poses.size()).first;
        poses.push_back(map::ba_pose(*kf, true));
      }
      observations.push_back(map::ba_observation(*kf, index, it->second, k));
      observation_ids.emplace_back(point_ids[k], kf_id);
    }
  }
  if (observations.size() < 10) return;
  optim::BaSettings s;
  s.bf = settings_.camera.bf;
  s.deterministic = settings_.deterministic;
  const auto& c = settings_.camera;
  optim::BaResult r;
  try {
    r = optim::bundle_adjust(poses, points, observations, {c.fx, c.fy, c.cx, c.cy}, s);
  } catch (const std::runtime_error&) {
    // Ceres could not solve this window: keep the map as it is and go on.
    ++stats_.bundle_adjustment_failures;
    return;
  }
  ++stats_.bundle_adjustments;
  for (const auto& [id, index] : pose_index) {
    if (poses[index].fixed) continue;
    map_.keyframe(id)->cam_from_world = map::from_pose_vector(r.cam_from_world[index]);
  }
  for (std::size_t k = 0; k < point_ids.size(); ++k) {
    map_.point(point_ids[k])->position = r.points_in_world[k];
  }
  for (std::size_t k = 0; k < observations.size(); ++k) {
    if (r.inliers[k]) continue;
    map_.erase_observation(observation_ids[k].first, observation_ids[k].second);
    ++stats_.ba_outliers_removed;
  }
  for (map::Id pid : point_ids) map_.update_normal_and_depth(pid);
  stats_.ms_bundle_adjustment +=
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace rdh::mapping
