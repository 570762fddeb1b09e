// Relocalisation of a lost frame (ORB-SLAM2's Tracking::Relocalization design, our code), and
// the BoW vectors keyframes carry for it. Split from tracker.cc: one purpose per file.
//
// With a vocabulary the candidates are the keyframe database's answer for the frame's bag of
// words, so the camera is found again wherever it is in the map; each candidate, best first:
// BoW-guided matching (>= 15 matches), PnP RANSAC from those matches, pose optimisation
// (>= 10 inliers), then, below 50 inliers, a projection search of the candidate's other points
// and a second optimisation. 50 inliers accept the pose (few wrong poses get that far);
// local-map tracking then refines it like any other frame. Without a vocabulary (library use
// without one) the newest keyframes are tried with brute-force matching instead.
// A tracker started in a loaded map (start_in_loaded_map) begins LOST and so takes this path
// from its first frame.
#include "rdh/optim/pose_optimizer.h"
#include "rdh/tracking/bow_matching.h"
#include "rdh/tracking/projection_search.h"
#include "rdh/tracking/rgbd_odometry.h"
#include "rdh/tracking/tracker.h"

#include <algorithm>
#include <set>
#include <stdexcept>
#include <utility>

namespace rdh::tracking {
namespace {

constexpr std::size_t kNewestCandidates = 10;
constexpr std::size_t kCovisiblesPerGroup = 10;
constexpr int kMinBowMatches = 15;
constexpr int kMinPnpInliers = 10;
constexpr int kMinRelocalisationInliers = 50;
/// A map started after a lost stretch is moved rigidly into an older one it relocalises in only
/// while it has fewer keyframes than this (ORB-SLAM3 keeps no map with fewer than 10).
constexpr long kMaxRejoiningKeyframes = 10;
constexpr float kBowRatio = 0.75F;
constexpr double kProjectionRadius = 3.0;

}  // namespace

void Tracker::set_vocabulary(std::shared_ptr<const place::Vocabulary> vocabulary) {
  if (next_index_ > 0) {
    throw std::logic_error("tracker: the vocabulary must be set before the first frame");
  }
  vocabulary_ = std::move(vocabulary);
}

void Tracker::start_in_loaded_map(bool keep_mapping) {
  if (next_index_ > 0) {
    throw std::logic_error("tracker: a map can only be loaded before the first frame");
  }
  if (map_.good_keyframes() == 0) {
    throw std::logic_error("tracker: the loaded map has no keyframes");
  }
  // LOST, not NOT_INITIALIZED: initialising would start a second map over the loaded one.
  state_ = TrackingState::Lost;
  localisation_only_ = !keep_mapping;
  has_velocity_ = false;
  for (auto it = map_.keyframes().rbegin(); it != map_.keyframes().rend(); ++it) {
    if (!it->second.bad) {
      reference_ = it->first;
      break;
    }
  }
  last_reference_ = reference_;
  last_from_reference_ = map::Isometry::Identity();
  for (const auto& [id, kf] : map_.keyframes())
    next_map_id_ = std::max(next_map_id_, kf.map_id + 1);
}

void Tracker::add_bow(map::KeyFrame& keyframe) const {
  if (!vocabulary_) return;
  vocabulary_->transform(keyframe.features.descriptors.data(), keyframe.features.size(),
                         place::direct_index_level(*vocabulary_), keyframe.bow,
                         keyframe.bow_features);
}

bool Tracker::relocalise(TrackStats& stats, const std::set<map::Id>& skipped) {
  std::vector<map::Id> candidates;
  place::FeatureVector frame_features;
  if (vocabulary_) {
    place::BowVector bow;
    vocabulary_->transform(current_.features.descriptors.data(), current_.features.size(),
                           place::direct_index_level(*vocabulary_), bow, frame_features);
    const auto found = map_.database().relocalisation_candidates(
        bow, [this](place::KeyframeId kf) { return map_.best_covisibles(kf, kCovisiblesPerGroup); },
        skipped);
    for (const auto& c : found) {
      const map::KeyFrame* kf = map_.keyframe(c.keyframe);
      if (kf != nullptr && !kf->bad) candidates.push_back(c.keyframe);
    }
  } else {
    for (auto it = map_.keyframes().rbegin();
         it != map_.keyframes().rend() && candidates.size() < kNewestCandidates; ++it) {
      if (!it->second.bad && skipped.count(it->first) == 0) candidates.push_back(it->first);
    }
  }
  stats.n_place_candidates = static_cast<int>(candidates.size());
  for (map::Id id : candidates) {
    if (relocalise_against(id, frame_features, stats)) {
      reference_ = id;
      stats.relocalised_keyframe = id;
      return true;
    }
  }
  current_.clear_matches();
  return false;
}

bool Tracker::rejoin_older_map(TrackStats& stats) {
  if (young_map_ < 0 || !vocabulary_) return false;
  const map::KeyFrame* ref = map_.keyframe(reference_);
  if (ref == nullptr || ref->map_id != young_map_) {
    // Loop closing has joined it to an older map meanwhile.
    if (ref != nullptr) forget_young_map();
    return false;
  }
  const auto own = std::count_if(young_keyframes_.begin(), young_keyframes_.end(), [&](map::Id id) {
    const map::KeyFrame* kf = map_.keyframe(id);
    return kf != nullptr && !kf->bad;
  });
  if (own >= kMaxRejoiningKeyframes) {
    // Its own drift can no longer be told from the gap's: loop closing, which bends the graph
    // instead of moving the map rigidly, joins it when the walk returns.
    forget_young_map();
    return false;
  }
  const Frame tracked = current_;
  const map::Id tracked_reference = reference_;
  const int tracked_inliers = inliers_;
  TrackStats attempt;
  if (!relocalise(attempt, young_keyframes_) || !track_local_map(attempt)) {
    if (attempt.relocalised_keyframe >= 0) undo_local_map();
    current_ = tracked;
    reference_ = tracked_reference;
    inliers_ = tracked_inliers;
    return false;
  }
  // A point seen in the young map's world at X lies at old_from_young * X in the older one's.
  const map::Isometry old_from_young = current_.cam_from_world.inverse() * tracked.cam_from_world;
  const map::Isometry young_from_old = old_from_young.inverse();
  map_.move_map(young_map_, map_.keyframe(reference_)->map_id, old_from_young);
  last_.cam_from_world = last_.cam_from_world * young_from_old;
  for (auto& [index, pose] : recent_poses_) pose = pose * young_from_old;
  forget_young_map();
  stats.method = TrackingMethod::RejoinedMap;
  stats.n_place_candidates = attempt.n_place_candidates;
  stats.relocalised_keyframe = attempt.relocalised_keyframe;
  stats.n_initial_matches = attempt.n_initial_matches;
  stats.n_local_matches = attempt.n_local_matches;
  stats.n_inliers = attempt.n_inliers;
  return true;
}

void Tracker::forget_young_map() {
  young_map_ = -1;
  young_keyframes_.clear();
}

bool Tracker::relocalise_against(map::Id candidate, const place::FeatureVector& frame_features,
                                 TrackStats& stats) {
  const map::KeyFrame* kf = map_.keyframe(candidate);
  if (kf == nullptr || kf->bad) return false;
  current_.clear_matches();
  const int n = vocabulary_ ? match_by_bow(current_, frame_features, *kf, map_, kBowRatio, true)
                            : match_keyframe_brute_force(current_, *kf, settings_.brute_force_ratio,
                                                         settings_.min_distance_rejection, true);
  stats.n_initial_matches = n;
  if (n < kMinBowMatches) return false;
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (std::size_t i = 0; i < current_.points.size(); ++i) {
    const map::MapPoint* mp = map_.point(current_.points[i]);
    if (mp == nullptr) continue;
    object.emplace_back(mp->position.x(), mp->position.y(), mp->position.z());
    image.emplace_back(current_.features.keys[i].x, current_.features.keys[i].y);
  }
  // The candidate's own pose is the guess PnP must beat.
  optim::PoseVector pose = map::to_pose_vector(map_.keyframe_pose(candidate));
  const OdometrySettings pnp;
  if (pnp_ransac(object, image, settings_.camera, pnp, pose) <
      static_cast<std::size_t>(kMinPnpInliers)) {
    return false;
  }
  current_.cam_from_world = map::from_pose_vector(pose);
  // The verified points give the pose; matches of unverified points (geometric check) that
  // agree with it count towards accepting it.
  if (optimise_pose() < kMinPnpInliers) return false;
  drop_outliers();
  int inliers = current_.matched_inliers();
  if (inliers < kMinRelocalisationInliers) {
    // More matches from the candidate's points by projection at the new pose; the matched
    // ones are marked so the search skips them.
    std::vector<map::Id> others;
    for (map::Id pid : current_.points) {
      if (map::MapPoint* mp = map_.point(pid)) mp->last_frame_seen = current_.index;
    }
    for (map::Id pid : kf->points) {
      const map::MapPoint* mp = map_.point(pid);
      if (mp != nullptr && mp->last_frame_seen != current_.index) others.push_back(pid);
    }
    const int added = match_local_points(current_, others, map_, kProjectionRadius, 0.9F);
    if (inliers + added < kMinRelocalisationInliers) return false;
    if (optimise_pose() < kMinPnpInliers) return false;
    drop_outliers();
    inliers = current_.matched_inliers();
  }
  return inliers >= kMinRelocalisationInliers;
}

}  // namespace rdh::tracking
