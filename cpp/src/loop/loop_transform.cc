// Step 2 of loop closing: verify a candidate geometrically and find the keyframe's pose in the
// loop side's world (see rdh/loop/loop_closing.h).
#include "rdh/loop/loop_closing.h"
#include "rdh/loop/se3_ransac.h"
#include "rdh/tracking/bow_matching.h"
#include "rdh/tracking/frame.h"
#include "rdh/tracking/projection_search.h"

#include <algorithm>
#include <cstdio>
#include <set>

namespace rdh::loop {
namespace {

constexpr float kBowRatio = 0.75F;
constexpr double kProjectionRadius = 3.0;
constexpr float kProjectionRatio = 0.9F;
/// Marker of points matched in the loop search (never a tracked frame's index).
constexpr long kLoopSearchMarker = -7;

/// Optimise the frame's pose against its matched points; outliers are unmatched. Returns
/// inliers.
int optimise_against_matches(tracking::Frame& f, const map::Map& map,
                             const map::FeatureCamera& camera) {
  const int inliers = f.optimise_pose(map, camera);
  for (std::size_t i = 0; i < f.points.size(); ++i) {
    if (f.outlier[i]) f.points[i] = map::kNone;
  }
  return inliers;
}

}  // namespace

void LoopClosing::count_rejected(RejectStage stage, int bow, int ransac, int inliers) {
  if (loop_trace_enabled()) {
    static const char* const names[] = {"bow", "ransac", "inliers"};
    std::fprintf(stderr, "loop-trace   rejected at %s: bow %d ransac %d inliers %d\n",
                 names[static_cast<int>(stage)], bow, ransac, inliers);
  }
  std::lock_guard<std::mutex> lock(state_mutex_);
  ++stats_.transform_rejected;
  switch (stage) {
    case RejectStage::Bow:
      ++stats_.rejected_bow;
      break;
    case RejectStage::Ransac:
      ++stats_.rejected_ransac;
      break;
    case RejectStage::Inliers:
      ++stats_.rejected_inliers;
      break;
  }
  stats_.best_rejected_bow = std::max(stats_.best_rejected_bow, bow);
  stats_.best_rejected_ransac = std::max(stats_.best_rejected_ransac, ransac);
  stats_.best_rejected_inliers = std::max(stats_.best_rejected_inliers, inliers);
}

bool LoopClosing::compute_loop(map::Id keyframe, const std::vector<map::Id>& candidates,
                               LoopMatch& match) {
  const map::KeyFrame* kf = map_.keyframe(keyframe);
  if (kf == nullptr || kf->bad) return false;
  const auto& cam = settings_.camera;
  for (map::Id candidate : candidates) {
    const map::KeyFrame* loop_kf = map_.keyframe(candidate);
    if (loop_kf == nullptr || loop_kf->bad) continue;
    if (loop_trace_enabled()) {
      std::fprintf(stderr, "loop-trace   verifying kf %ld (frame %ld) against kf %ld (frame %ld)\n",
                   keyframe, kf->frame_index, candidate, loop_kf->frame_index);
    }
    // The keyframe as a frame with no matches: its keypoints are matched afresh to the loop
    // side's points.
    tracking::Frame f;
    f.index = kLoopSearchMarker;
    f.features = kf->features;
    f.cam_from_world = kf->cam_from_world;
    f.clear_matches();
    const int n_bow = tracking::match_by_bow(f, kf->bow_features, *loop_kf, map_, kBowRatio, true);
    if (n_bow < loop_settings_.min_bow_matches) {
      count_rejected(RejectStage::Bow, n_bow, 0, 0);
      continue;
    }
    std::vector<Correspondence3d> pairs;
    std::vector<std::size_t> pair_keypoint;
    for (std::size_t i = 0; i < f.points.size(); ++i) {
      const map::MapPoint* mp = map_.point(f.points[i]);
      if (mp == nullptr || !(f.features.depth[i] > 0)) continue;
      Correspondence3d c;
      c.in_camera = f.features.unproject(i);
      c.in_world = mp->position;
      c.uvr = {f.features.keys[i].x, f.features.keys[i].y, f.features.u_right[i]};
      c.sigma = f.features.scales[static_cast<std::size_t>(f.features.keys[i].level)];
      pairs.push_back(c);
      pair_keypoint.push_back(i);
    }
    Se3RansacSettings rs;
    rs.bf = cam.bf;
    const Se3RansacResult ransac = se3_ransac(pairs, cam, rs);
    if (!ransac.found) {
      count_rejected(RejectStage::Ransac, n_bow, ransac.n_inliers, 0);
      continue;
    }
    // Keep the RANSAC inliers, then search the loop side's neighbourhood by projection at the
    // RANSAC pose for more matches.
    const std::vector<map::Id> bow_points = f.points;
    f.points.assign(f.features.size(), map::kNone);
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      if (ransac.inliers[k]) f.points[pair_keypoint[k]] = bow_points[pair_keypoint[k]];
    }
    f.cam_from_world = ransac.cam_from_world;
    std::vector<map::Id> group = {candidate};
    for (map::Id id : map_.best_covisibles(candidate, 0)) group.push_back(id);
    std::set<map::Id> seen;
    std::vector<map::Id> loop_points;
    for (map::Id id : group) {
      for (map::Id pid : map_.keyframe(id)->points) {
        if (pid != map::kNone && map_.point(pid) != nullptr && seen.insert(pid).second) {
          loop_points.push_back(pid);
        }
      }
    }
    // The projection search marks points already matched and counts visibility for tracking;
    // the loop search must leave both as they were.
    std::vector<std::pair<long, int>> saved;
    saved.reserve(loop_points.size());
    for (map::Id pid : loop_points) {
      const map::MapPoint* mp = map_.point(pid);
      saved.emplace_back(mp->last_frame_seen, mp->visible);
    }
    for (map::Id pid : f.points) {
      if (map::MapPoint* mp = map_.point(pid)) mp->last_frame_seen = kLoopSearchMarker;
    }
    tracking::match_local_points(f, loop_points, map_, kProjectionRadius, kProjectionRatio);
    for (std::size_t k = 0; k < loop_points.size(); ++k) {
      map::MapPoint* mp = map_.point(loop_points[k]);
      mp->last_frame_seen = saved[k].first;
      mp->visible = saved[k].second;
    }
    const int inliers = optimise_against_matches(f, map_, cam);
    if (inliers < loop_settings_.min_inliers) {
      count_rejected(RejectStage::Inliers, n_bow, ransac.n_inliers, inliers);
      continue;
    }
    match.loop_keyframe = candidate;
    match.cam_from_world = f.cam_from_world;
    match.points = f.points;
    match.bow_matches = n_bow;
    match.ransac_inliers = ransac.n_inliers;
    match.inliers = inliers;
    return true;
  }
  return false;
}

}  // namespace rdh::loop
