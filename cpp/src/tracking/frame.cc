#include "rdh/tracking/frame.h"

#include "rdh/optim/pose_optimizer.h"

#include <algorithm>

namespace rdh::tracking {
namespace {

// Below this many verified matches the pose cannot rest on them alone.
constexpr std::size_t kMinVerifiedMatches = 40;
// 95 % quantile of the chi-square distribution with 6 degrees of freedom (a pose).
constexpr double kPoseChangeChi2 = 12.592;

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
  // Unverified matches are judged by the pose the others give; those that agree may then only
  // refine it (refine_with_agreeing).
  std::vector<optim::PoseObservation> used;
  std::vector<std::size_t> used_index;
  std::vector<std::size_t> judged;  // positions in obs
  for (std::size_t k = 0; k < obs.size(); ++k) {
    if (is_unverified[k] && !pose_from_unverified) {
      judged.push_back(k);
    } else {
      used.push_back(obs[k]);
      used_index.push_back(index[k]);
    }
  }
  if (used.size() < 3) {
    for (std::size_t k : judged) outlier[index[k]] = true;
    return 0;
  }
  optim::PoseOptimSettings ps;
  ps.bf = camera.bf;
  ps.disparity_weight = camera.disparity_weight;
  const auto r = optim::optimize_pose(used, camera, map::to_pose_vector(cam_from_world), ps);
  cam_from_world = map::from_pose_vector(r.cam_from_world);
  for (std::size_t k = 0; k < used_index.size(); ++k) outlier[used_index[k]] = !r.inliers[k];
  std::vector<optim::PoseObservation> agreeing;
  for (std::size_t k : judged) {
    outlier[index[k]] = !features.reprojects(index[k], cam_from_world, obs[k].point_in_world);
    if (!outlier[index[k]]) agreeing.push_back(obs[k]);
  }
  refine_with_agreeing(used, used_index, r, agreeing, camera);
  return inliers_among(used_index);
}

void Frame::refine_with_agreeing(const std::vector<optim::PoseObservation>& verified,
                                 const std::vector<std::size_t>& verified_index,
                                 const optim::PoseOptimResult& verified_result,
                                 const std::vector<optim::PoseObservation>& agreeing,
                                 const map::FeatureCamera& camera) {
  if (agreeing.empty()) return;
  std::vector<optim::PoseObservation> inliers;
  std::vector<std::size_t> inlier_index;
  for (std::size_t k = 0; k < verified.size(); ++k) {
    if (!verified_result.inliers[k]) continue;
    inliers.push_back(verified[k]);
    inlier_index.push_back(verified_index[k]);
  }
  if (inliers.size() < 3) return;
  const std::size_t n_inliers = inliers.size();
  inliers.insert(inliers.end(), agreeing.begin(), agreeing.end());
  optim::PoseOptimSettings ps;
  ps.bf = camera.bf;
  ps.disparity_weight = camera.disparity_weight;
  const auto joint = optim::optimize_pose(inliers, camera, verified_result.cam_from_world, ps);
  // The verified points' chi-square rise from their own optimum to the joint pose is, to first
  // order, the pose change's Mahalanobis distance under their information: the agreeing points
  // may settle what the verified ones leave loose, never pull the pose where they disagree.
  double rise = 0.0;
  double own = 0.0;
  double dof = -6.0;
  for (std::size_t k = 0; k < n_inliers; ++k) {
    const double at_own = optim::observation_chi2(
        inliers[k], camera, camera.bf, verified_result.cam_from_world, camera.disparity_weight);
    rise += optim::observation_chi2(inliers[k], camera, camera.bf, joint.cam_from_world,
                                    camera.disparity_weight) -
            at_own;
    own += at_own;
    dof += inliers[k].stereo ? 3.0 : 2.0;
  }
  // The same rise in the verified points' own residual scale (sigma is the pixel noise bound,
  // the keypoints' actual noise is often far below it).
  const double variance_factor = dof > 0.0 ? own / dof : 1.0;
  // Central points alone leave rotation and sideways translation nearly interchangeable, and the
  // young map's points carry their one keyframe's depth errors in common: their own optimum is
  // centimetres off and the bound would keep it.
  if (!verified_view_only && !(rise <= kPoseChangeChi2 * variance_factor)) return;
  cam_from_world = map::from_pose_vector(joint.cam_from_world);
  for (std::size_t k = 0; k < n_inliers; ++k) outlier[inlier_index[k]] = !joint.inliers[k];
}

int Frame::inliers_among(const std::vector<std::size_t>& matches) const {
  int n = 0;
  for (std::size_t i : matches) n += outlier[i] ? 0 : 1;
  return n;
}

}  // namespace rdh::tracking
