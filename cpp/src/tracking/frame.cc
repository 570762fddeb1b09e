#include "rdh/tracking/frame.h"

#include "rdh/optim/pose_optimizer.h"

namespace rdh::tracking {

int Frame::matched_inliers() const {
  int n = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (points[i] != map::kNone && !outlier[i]) ++n;
  }
  return n;
}

void Frame::clear_matches() {
  points.assign(features.size(), map::kNone);
  outlier.assign(features.size(), false);
}

int Frame::optimise_pose(const map::Map& map, const map::FeatureCamera& camera) {
  std::vector<optim::PoseObservation> obs;
  std::vector<std::size_t> index;
  std::vector<std::size_t> unverified;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const map::MapPoint* mp = map.point(points[i]);
    if (mp == nullptr) {
      points[i] = map::kNone;
      continue;
    }
    if (mp->unverified) {
      unverified.push_back(i);
      continue;
    }
    optim::PoseObservation o;
    o.point_in_world = mp->position;
    o.pixel = {features.keys[i].x, features.keys[i].y};
    o.sigma = features.scales[static_cast<std::size_t>(features.keys[i].level)];
    if (features.u_right[i] >= 0) {
      o.stereo = true;
      o.u_right = features.u_right[i];
    }
    obs.push_back(o);
    index.push_back(i);
  }
  if (obs.size() < 3) {
    for (std::size_t i : unverified) outlier[i] = true;
    return 0;
  }
  optim::PoseOptimSettings ps;
  ps.bf = camera.bf;
  const auto r = optim::optimize_pose(obs, {camera.fx, camera.fy, camera.cx, camera.cy},
                                      map::to_pose_vector(cam_from_world), ps);
  cam_from_world = map::from_pose_vector(r.cam_from_world);
  for (std::size_t k = 0; k < index.size(); ++k) outlier[index[k]] = !r.inliers[k];
  // Unverified matches are judged by the pose the others gave, without steering it.
  for (std::size_t i : unverified) {
    outlier[i] = !features.reprojects(i, cam_from_world, map.point(points[i])->position);
  }
  return r.n_inliers;
}

}  // namespace rdh::tracking
