#include "rdh/loop/global_ba.h"

#include "rdh/map/ba_problem.h"

#include <map>

namespace rdh::loop {

GlobalBaProblem gather_global_ba(const map::Map& map) {
  GlobalBaProblem p;
  std::map<map::Id, std::size_t> pose_index;
  for (const auto& [id, kf] : map.keyframes()) {
    if (kf.bad) continue;
    pose_index[id] = p.poses.size();
    p.keyframes.push_back(id);
    // The first good keyframe holds the gauge, and each map not yet merged its own.
    p.poses.push_back(map::ba_pose(kf, p.poses.empty() || kf.anchors_map));
  }
  for (const auto& [pid, mp] : map.points()) {
    // Unverified points (geometric check) may lie on people: they must not move the poses.
    if (mp.unverified) continue;
    const std::size_t point = p.positions.size();
    bool any = false;
    for (const auto& [kf_id, index] : mp.observations) {
      const auto it = pose_index.find(kf_id);
      if (it == pose_index.end()) continue;
      p.observations.push_back(map::ba_observation(*map.keyframe(kf_id), index, it->second, point));
      any = true;
    }
    if (!any) continue;
    p.points.push_back(pid);
    p.positions.push_back(mp.position);
  }
  return p;
}

optim::BaResult solve_global_ba(const GlobalBaProblem& problem, const slam::SlamSettings& settings,
                                const std::atomic<bool>* abort) {
  optim::BaSettings s;
  s.iterations_first = 10;
  s.single_round = true;
  s.bf = settings.camera.bf;
  s.disparity_weight = settings.camera.disparity_weight;
  s.single_thread = settings.deterministic;
  s.abort = abort;
  const auto& c = settings.camera;
  return optim::bundle_adjust(problem.poses, problem.positions, problem.observations, c, s);
}

void apply_global_ba(map::Map& map, const GlobalBaProblem& problem, const optim::BaResult& result) {
  map.bump_pose_epoch();
  // Correction of each keyframe: (pose before, pose after).
  std::map<map::Id, std::pair<map::Isometry, map::Isometry>> corrected;
  for (std::size_t k = 0; k < problem.keyframes.size(); ++k) {
    map::KeyFrame* kf = map.keyframe(problem.keyframes[k]);
    if (kf == nullptr || kf->bad) continue;
    const map::Isometry after = map::from_pose_vector(result.cam_from_world[k]);
    corrected[kf->id] = {kf->cam_from_world, after};
    kf->cam_from_world = after;
  }
  // Keyframes made since the copy: their parents are older, so id order meets parents first.
  for (const auto& [id, kf_const] : map.keyframes()) {
    if (kf_const.bad || corrected.count(id) != 0) continue;
    map::KeyFrame* kf = map.keyframe(id);
    const auto parent = corrected.find(kf->parent);
    if (parent == corrected.end()) continue;
    const map::Isometry before = kf->cam_from_world;
    const map::Isometry after = before * parent->second.first.inverse() * parent->second.second;
    corrected[id] = {before, after};
    kf->cam_from_world = after;
  }
  std::map<map::Id, std::size_t> point_index;
  for (std::size_t k = 0; k < problem.points.size(); ++k) point_index[problem.points[k]] = k;
  std::vector<map::Id> moved;
  for (const auto& [pid, mp_const] : map.points()) moved.push_back(pid);
  for (map::Id pid : moved) {
    map::MapPoint* mp = map.point(pid);
    if (mp == nullptr) continue;
    const auto it = point_index.find(pid);
    if (it != point_index.end()) {
      mp->position = result.points_in_world[it->second];
    } else {
      const auto ref = corrected.find(mp->reference_keyframe);
      if (ref == corrected.end()) continue;
      const Eigen::Vector3d in_camera = ref->second.first * mp->position;
      mp->position = ref->second.second.inverse() * in_camera;
    }
    map.update_normal_and_depth(pid);
  }
}

}  // namespace rdh::loop
