#include "rdh/tracking/frame.h"

#include "rdh/optim/pose_optimizer.h"

#include <algorithm>

namespace rdh::tracking {
namespace {

// Below this many verified matches the pose cannot rest on them alone.
constexpr std::size_t kMinVerifiedMatches = 40;

}  // namespace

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
  std::vector<bool> is_unverified;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const map::MapPoint* mp = map.point(points[i]);
    if (mp == nullptr) {
      points[i] = map::kNone;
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
    is_unverified.push_back(mp->unverified);
  }
  const auto n_unverified =
      static_cast<std::size_t>(std::count(is_unverified.begin(), is_unverified.end(), true));
  pose_from_unverified = n_unverified > 0 && obs.size() - n_unverified < kMinVerifiedMatches;
  // Unverified matches are judged by the pose the others give, without steering it.
  std::vector<optim::PoseObservation> used;
  std::vector<std::size_t> used_index;
  std::vector<std::size_t> judged;
  for (std::size_t k = 0; k < obs.size(); ++k) {
    if (is_unverified[k] && !pose_from_unverified) {
      judged.push_back(index[k]);
    } else {
      used.push_back(obs[k]);
      used_index.push_back(index[k]);
    }
  }
  if (used.size() < 3) {
    for (std::size_t i : judged) outlier[i] = true;
    return 0;
  }
  optim::PoseOptimSettings ps;
  ps.bf = camera.bf;
  const auto r = optim::optimize_pose(used, camera, map::to_pose_vector(cam_from_world), ps);
  cam_from_world = map::from_pose_vector(r.cam_from_world);
  for (std::size_t k = 0; k < used_index.size(); ++k) outlier[used_index[k]] = !r.inliers[k];
  for (std::size_t i : judged) {
    outlier[i] = !features.reprojects(i, cam_from_world, map.point(points[i])->position);
  }
  return r.n_inliers;
}

}  // namespace rdh::tracking
