#include "rdh/tracking/tracker.h"

#include "rdh/optim/pose_optimizer.h"
#include "rdh/orb/extractor.h"
#include "rdh/slam/thread_cpu.h"
#include "rdh/tracking/projection_search.h"
#include "rdh/tracking/rgbd_odometry.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <map>
#include <stdexcept>
#include <utility>

namespace rdh::tracking {
namespace {

using Clock = std::chrono::steady_clock;
using slam::thread_cpu_ms;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// Geometric check: a point is verified once this many frames found it where a static point
// would be, with at most one inconsistent frame per kConsistentPerInconsistent consistent ones.
constexpr int kVerifyFrames = 5;
constexpr int kConsistentPerInconsistent = 5;
// Mask values as the pixels of a cv::Mat hold them.
constexpr auto kUnknownPixel = static_cast<std::uint8_t>(MaskValue::Unknown);
constexpr auto kPersonPixel = static_cast<std::uint8_t>(MaskValue::Person);

// Matches needed: ORB-SLAM2's RGB-D numbers.
constexpr int kMinMotionMatches = 20;
constexpr int kMinReferenceMatches = 15;
constexpr int kMinInitialInliers = 10;
constexpr int kMinLocalInliers = 30;
// Verified and agreeing unverified inliers that also make a frame tracked (relocalisation's 50).
constexpr int kMinAgreedInliers = 50;
constexpr int kMaxLocalKeyframes = 80;
constexpr double kLastFrameRadius = 7.0;
constexpr double kLocalMapRadius = 3.0;
// ORB-SLAM2's RGB-D bound on keyframes waiting for a busy local mapping.
constexpr std::size_t kMaxQueuedKeyframes = 3;
// A new map's first pose is the last tracked one moved on by the velocity it had, at most this
// many frames: constant velocity is a poor guess for longer than about a second.
constexpr long kMaxChainedFrames = 30;
// ... that velocity the mean over this many frames before the loss: the frames just before it
// are often the worst tracked (what made tracking fail was already in view), and a gap
// multiplies one frame's error by its length.
constexpr std::size_t kChainVelocityFrames = 10;

// The constant per-frame motion that repeated `frames` times gives `motion` (a screw motion).
map::Isometry per_frame_motion(const map::Isometry& motion, long frames) {
  const Eigen::AngleAxisd total(motion.rotation());
  const Eigen::Matrix3d step_rotation =
      Eigen::AngleAxisd(total.angle() / static_cast<double>(frames), total.axis())
          .toRotationMatrix();
  // k steps move by (sum_j R^j) t: solve that for the step's translation.
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d power = Eigen::Matrix3d::Identity();
  for (long j = 0; j < frames; ++j) {
    sum += power;
    power = step_rotation * power;
  }
  map::Isometry step = map::Isometry::Identity();
  step.linear() = step_rotation;
  step.translation() = sum.colPivHouseholderQr().solve(motion.translation());
  return step;
}

}  // namespace

Tracker::Tracker(const slam::SlamSettings& settings, map::Map& map,
                 std::function<void(map::Id)> on_keyframe, map::MapAccess map_access)
    : settings_(settings),
      map_(map),
      on_keyframe_(std::move(on_keyframe)),
      map_access_(map_access) {
  slam::validate(settings_);
}

TrackStats Tracker::track(const cv::Mat& gray, const cv::Mat& depth, const cv::Mat& mask,
                          bool person_in_view, double timestamp) {
  const auto& cam = settings_.camera;
  if (gray.type() != CV_8UC1 || gray.cols != cam.width || gray.rows != cam.height) {
    throw std::invalid_argument("tracker: the grey image must be CV_8U of the camera's size");
  }
  if (depth.type() != CV_32FC1 || depth.size() != gray.size()) {
    throw std::invalid_argument("tracker: depth must be CV_32F metres of the grey size");
  }
  const auto t_start = Clock::now();
  const double cpu_start = thread_cpu_ms();
  TrackStats stats;
  const double extract_cpu_correction = extract_frame(gray, depth, mask, timestamp);
  current_.person_in_view = person_in_view;
  stats.n_features = static_cast<int>(current_.features.size());
  for (double d : current_.features.depth) stats.n_with_depth += d > 0 ? 1 : 0;
  stats.ms_extract = ms_since(t_start);
  stats.cpu_ms_extract = thread_cpu_ms() - cpu_start + extract_cpu_correction;

  std::unique_lock<std::mutex> lock = map_access_.lock();
  bool ok = false;
  if (state_ == TrackingState::NotInitialized) {
    const auto t0 = Clock::now();
    const double cpu0 = thread_cpu_ms();
    ok = initialise();
    stats.ms_mapping = ms_since(t0);
    stats.cpu_ms_mapping = thread_cpu_ms() - cpu0;
    if (ok) {
      stats.method = TrackingMethod::Initialisation;
      stats.keyframe = true;
      stats.n_inliers = stats.n_with_depth;
    }
  } else {
    ok = track_in_map(stats);
  }
  record_frame(ok, timestamp);
  stats.state = state_;
  stats.n_keyframes = static_cast<int>(map_.good_keyframes());
  stats.n_map_points = static_cast<int>(map_.points().size());
  if (stats.n_inliers == 0 && ok) stats.n_inliers = inliers_;
  stats.ms_total = ms_since(t_start);
  stats.cpu_ms_total = thread_cpu_ms() - cpu_start + extract_cpu_correction;
  return stats;
}

double Tracker::extract_frame(const cv::Mat& gray, const cv::Mat& depth, const cv::Mat& mask,
                              double timestamp) {
  const auto& cam = settings_.camera;
  double extract_cpu_correction = 0.0;
  // Under the geometric check only person pixels block keypoints; unknown ones only tag them.
  const bool tag_unknown = settings_.geometric_check && !mask.empty();
  const cv::Mat blocked = tag_unknown ? cv::Mat(mask == kPersonPixel) : mask;
  orb::Features extracted = orb::extract_orb(gray, blocked, settings_.orb, &extract_cpu_correction);
  std::vector<float> z(extracted.keypoints.size());
  for (std::size_t i = 0; i < z.size(); ++i) {
    z[i] = static_cast<float>(depth_at(depth, extracted.keypoints[i].x, extracted.keypoints[i].y,
                                       cam.min_depth, cam.max_depth));
  }
  current_ = Frame{};
  current_.index = next_index_++;
  current_.timestamp = timestamp;
  current_.features = map::make_features(std::move(extracted), z, cam, settings_.orb);
  if (tag_unknown) {
    auto& f = current_.features;
    f.unknown.assign(f.size(), false);
    for (std::size_t i = 0; i < f.size(); ++i) {
      const int x = std::clamp(static_cast<int>(std::lround(f.keys[i].x)), 0, mask.cols - 1);
      const int y = std::clamp(static_cast<int>(std::lround(f.keys[i].y)), 0, mask.rows - 1);
      f.unknown[i] = mask.at<std::uint8_t>(y, x) == kUnknownPixel;
    }
  }
  current_.clear_matches();
  return extract_cpu_correction;
}

bool Tracker::track_in_map(TrackStats& stats) {
  // Local mapping (possibly in its own thread) may have culled the reference keyframe.
  if (const map::KeyFrame* ref = map_.keyframe(reference_); ref == nullptr || ref->bad) {
    for (auto it = map_.keyframes().rbegin(); it != map_.keyframes().rend(); ++it) {
      if (!it->second.bad) {
        reference_ = it->first;
        break;
      }
    }
  }
  // The last frame's pose follows its reference keyframe's latest optimisation.
  last_.cam_from_world = last_from_reference_ * map_.keyframe_pose(last_reference_);
  const auto t0 = Clock::now();
  bool ok = false;
  if (state_ == TrackingState::Ok && has_velocity_) ok = track_motion_model(stats);
  if (ok) {
    stats.method = TrackingMethod::MotionModel;
  } else if (state_ == TrackingState::Lost) {
    ok = relocalise(stats);
    if (ok) {
      stats.method = TrackingMethod::Relocalisation;
    } else if (may_start_new_map()) {
      stats.ms_initial = ms_since(t0);
      const auto t1 = Clock::now();
      const double cpu1 = thread_cpu_ms();
      start_new_map(stats);
      stats.ms_mapping = ms_since(t1);
      stats.cpu_ms_mapping = thread_cpu_ms() - cpu1;
      return true;
    }
  } else {
    ok = track_reference_keyframe(stats);
    if (ok) stats.method = TrackingMethod::ReferenceKeyframe;
  }
  stats.ms_initial = ms_since(t0);
  if (ok) {
    const auto t1 = Clock::now();
    ok = track_local_map(stats);
    // A wrong constant-velocity prediction (a turn that stops or starts between two frames)
    // can pass the last-frame matching with a few chance matches and then leave too few
    // local-map inliers. The reference keyframe (descriptor matching and PnP RANSAC, which do
    // not depend on the prediction) gets a second try before the frame counts as lost.
    // The failed attempt is undone first: its pose was wrong, so what it counted as seen
    // and found in the map points is too.
    if (!ok && stats.method == TrackingMethod::MotionModel) {
      undo_local_map();
      if (track_reference_keyframe(stats)) {
        stats.method = TrackingMethod::ReferenceKeyframe;
        ok = track_local_map(stats);
      }
    }
    if (ok) rejoin_older_map(stats);
    stats.ms_local_map = ms_since(t1);
    if (ok) check_unverified_points(stats);
  }
  if (!ok) {
    has_velocity_ = false;
    return false;
  }
  // A velocity needs two consecutive tracked frames: after a lost stretch `last_` is the
  // last frame tracked before it, far from this one.
  has_velocity_ = state_ == TrackingState::Ok;
  if (has_velocity_) velocity_ = current_.cam_from_world * last_.cam_from_world.inverse();
  const auto t2 = Clock::now();
  if (!localisation_only_ && need_keyframe(stats)) {
    create_keyframe();
    stats.keyframe = true;
    stats.ms_keyframe = ms_since(t2);
    const auto t3 = Clock::now();
    const double cpu3 = thread_cpu_ms();
    on_keyframe_(reference_);
    // The frame is the keyframe: it follows the keyframe's local BA and loop correction.
    current_.cam_from_world = map_.keyframe_pose(reference_);
    stats.ms_mapping = ms_since(t3);
    stats.cpu_ms_mapping = thread_cpu_ms() - cpu3;
  } else {
    stats.ms_keyframe = ms_since(t2);
  }
  return true;
}

void Tracker::record_frame(bool ok, double timestamp) {
  FrameRecord record;
  record.timestamp = timestamp;
  if (ok) {
    state_ = TrackingState::Ok;
    drop_outliers();
    // Local mapping may have culled the reference keyframe; the newest keyframe is kept.
    const map::KeyFrame* ref = map_.keyframe(reference_);
    if (ref == nullptr || ref->bad) {
      reference_ = map_.keyframes().empty() ? map::kNone : map_.keyframes().rbegin()->first;
    }
    record.tracked = true;
    record.reference = reference_;
    record.cam_from_reference = current_.cam_from_world * map_.keyframe_pose(reference_).inverse();
    last_ = current_;
    last_reference_ = reference_;
    last_tracked_index_ = current_.index;
    failed_relocalisations_ = 0;
    if (!recent_poses_.empty() && recent_poses_.back().first + 1 != current_.index) {
      recent_poses_.clear();
    }
    recent_poses_.emplace_back(current_.index, current_.cam_from_world);
    if (recent_poses_.size() > kChainVelocityFrames + 1) recent_poses_.pop_front();
    last_from_reference_ = record.cam_from_reference;
  } else if (state_ != TrackingState::NotInitialized) {
    state_ = TrackingState::Lost;
  }
  records_.push_back(record);
}

int Tracker::depth_backed_keypoints() const {
  int with_depth = 0;
  for (double d : current_.features.depth) with_depth += d > 0 ? 1 : 0;
  return with_depth;
}

bool Tracker::initialise() {
  if (depth_backed_keypoints() < settings_.min_init_points) return false;
  current_.cam_from_world = map::Isometry::Identity();
  make_map_keyframe(map::kNone, 0);
  return true;
}

void Tracker::make_map_keyframe(map::Id gap_parent, long map_id) {
  map::KeyFrame kf;
  kf.frame_index = current_.index;
  kf.timestamp = current_.timestamp;
  kf.cam_from_world = current_.cam_from_world;
  kf.features = current_.features;
  kf.map_id = map_id;
  kf.parent = gap_parent;
  kf.bridges_gap = gap_parent != map::kNone;
  kf.anchors_map = gap_parent != map::kNone;
  add_bow(kf);
  const map::Id id = map_.add_keyframe(std::move(kf)).id;
  if (gap_parent != map::kNone) map_.keyframe(gap_parent)->children.insert(id);
  current_.clear_matches();
  for (std::size_t i = 0; i < current_.features.size(); ++i) {
    if (current_.features.depth[i] <= 0) continue;
    const map::KeyFrame* k = map_.keyframe(id);
    const auto& p = map_.add_point(k->unproject_world(i), id, i);
    current_.points[i] = p.id;
    mark_unverified(p.id, i);
  }
  reference_ = id;
  last_keyframe_frame_ = current_.index;
  map_start_frame_ = current_.index;
  person_seen_in_map_ = current_.person_in_view;
  on_keyframe_(id);
  inliers_ = depth_backed_keypoints();
}

bool Tracker::may_start_new_map() {
  // Only a tracker that has had a pose in this run can chain a new map to it.
  if (settings_.relocalisation_frames <= 0 || localisation_only_ || last_tracked_index_ < 0) {
    return false;
  }
  // Frames that show too little to start a map (a dark or blank stretch) use up no tries.
  if (depth_backed_keypoints() < settings_.min_init_points) return false;
  return ++failed_relocalisations_ > settings_.relocalisation_frames;
}

void Tracker::start_new_map(TrackStats& stats) {
  const long gap = std::min(current_.index - last_tracked_index_, kMaxChainedFrames);
  map::Isometry pose = last_.cam_from_world;
  if (recent_poses_.size() >= 2) {
    const auto& [first_index, first_pose] = recent_poses_.front();
    const auto& [last_index, last_pose] = recent_poses_.back();
    const map::Isometry step =
        per_frame_motion(last_pose * first_pose.inverse(), last_index - first_index);
    for (long k = 0; k < gap; ++k) pose = step * pose;
  }
  current_.cam_from_world = pose;
  // The parent across the gap: the keyframe the last tracked frame was tracked against, or the
  // newest one if local mapping has culled it since.
  map::Id parent = last_reference_;
  if (const map::KeyFrame* p = map_.keyframe(parent); p == nullptr || p->bad) {
    parent = map::kNone;
    for (auto it = map_.keyframes().rbegin(); it != map_.keyframes().rend(); ++it) {
      if (!it->second.bad) {
        parent = it->first;
        break;
      }
    }
  }
  young_map_ = next_map_id_;
  make_map_keyframe(parent, next_map_id_++);
  young_keyframes_ = {reference_};
  has_velocity_ = false;
  recent_poses_.clear();
  failed_relocalisations_ = 0;
  stats.method = TrackingMethod::NewMap;
  stats.keyframe = true;
  stats.n_inliers = inliers_;
}

int Tracker::optimise_pose() {
  // A point is verified at the earliest after kVerifyFrames consistent frames, checked after
  // each pose. A person the thermal camera sees may have others beside them outside its view.
  person_seen_in_map_ = person_seen_in_map_ || current_.person_in_view;
  current_.verified_view_only =
      !person_seen_in_map_ && current_.index - map_start_frame_ <= kVerifyFrames;
  return current_.optimise_pose(map_, settings_.camera);
}

void Tracker::drop_outliers() {
  for (std::size_t i = 0; i < current_.points.size(); ++i) {
    if (current_.outlier[i]) {
      current_.points[i] = map::kNone;
      current_.outlier[i] = false;
    }
  }
}

bool Tracker::track_motion_model(TrackStats& stats) {
  current_.clear_matches();
  current_.cam_from_world = velocity_ * last_.cam_from_world;
  int n = match_last_frame(current_, last_, map_, kLastFrameRadius, true);
  if (n < kMinMotionMatches) {
    current_.clear_matches();
    n = match_last_frame(current_, last_, map_, 2 * kLastFrameRadius, true);
  }
  stats.n_initial_matches = n;
  if (n < kMinMotionMatches) return false;
  const int inliers = optimise_pose();
  drop_outliers();
  return inliers >= kMinInitialInliers;
}

bool Tracker::track_reference_keyframe(TrackStats& stats) {
  const map::KeyFrame* ref = map_.keyframe(reference_);
  if (ref == nullptr) return false;
  current_.clear_matches();
  current_.cam_from_world = last_.cam_from_world;
  const int n = match_keyframe_brute_force(current_, *ref, settings_.brute_force_ratio,
                                           settings_.min_distance_rejection, true);
  stats.n_initial_matches = n;
  if (n < kMinReferenceMatches) return false;
  // A robust start: the last pose may be far off after a fast motion or a lost stretch.
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (std::size_t i = 0; i < current_.points.size(); ++i) {
    const map::MapPoint* mp = map_.point(current_.points[i]);
    if (mp == nullptr) continue;
    object.emplace_back(mp->position.x(), mp->position.y(), mp->position.z());
    image.emplace_back(current_.features.keys[i].x, current_.features.keys[i].y);
  }
  OdometrySettings pnp;
  optim::PoseVector pose = map::to_pose_vector(current_.cam_from_world);
  pnp_ransac(object, image, settings_.camera, pnp, pose);
  current_.cam_from_world = map::from_pose_vector(pose);
  const int inliers = optimise_pose();
  drop_outliers();
  return inliers >= kMinInitialInliers;
}

void Tracker::update_local_map() {
  // Nothing of this attempt has touched the map yet: save what it may change.
  auto& undo = local_map_undo_;
  undo.reference = reference_;
  undo.keyframe_marks.clear();
  undo.points.clear();
  const auto save_point = [&undo](const map::MapPoint& mp) {
    undo.points.push_back(
        {mp.id, mp.visible, mp.found, mp.last_frame_seen, mp.track_reference_frame});
  };
  for (map::Id pid : current_.points) {
    if (const map::MapPoint* mp = map_.point(pid)) save_point(*mp);
  }
  // Keyframes that see the frame's points, by how many they see.
  std::map<map::Id, int> counts;
  for (map::Id pid : current_.points) {
    const map::MapPoint* mp = map_.point(pid);
    if (mp == nullptr) continue;
    for (const auto& [kf, index] : mp->observations) ++counts[kf];
  }
  local_keyframes_.clear();
  map::Id best = map::kNone;
  int best_count = 0;
  for (const auto& [id, c] : counts) {
    map::KeyFrame* kf = map_.keyframe(id);
    if (kf == nullptr || kf->bad) continue;
    if (c > best_count) {
      best_count = c;
      best = id;
    }
    local_keyframes_.push_back(id);
    undo.keyframe_marks.emplace_back(id, kf->track_reference_frame);
    kf->track_reference_frame = current_.index;
  }
  const std::size_t direct = local_keyframes_.size();
  // The spanning tree crosses into another map at a gap; the local map stays in this one.
  const map::KeyFrame* best_kf = map_.keyframe(best);
  const long map_id = best_kf != nullptr ? best_kf->map_id : 0;
  const auto add = [&](map::Id id) {
    map::KeyFrame* kf = map_.keyframe(id);
    if (kf == nullptr || kf->bad || kf->track_reference_frame == current_.index) return;
    if (kf->map_id != map_id) return;
    undo.keyframe_marks.emplace_back(id, kf->track_reference_frame);
    kf->track_reference_frame = current_.index;
    local_keyframes_.push_back(id);
  };
  for (std::size_t k = 0; k < direct; ++k) {
    if (local_keyframes_.size() >= kMaxLocalKeyframes) break;
    const map::Id id = local_keyframes_[k];
    for (map::Id n : map_.best_covisibles(id, 10)) add(n);
    const map::KeyFrame* kf = map_.keyframe(id);
    const std::vector<map::Id> children(kf->children.begin(), kf->children.end());
    for (map::Id c : children) add(c);
    add(kf->parent);
  }
  if (best != map::kNone) reference_ = best;

  local_points_.clear();
  for (map::Id id : local_keyframes_) {
    for (map::Id pid : map_.keyframe(id)->points) {
      map::MapPoint* mp = map_.point(pid);
      if (mp == nullptr || mp->track_reference_frame == current_.index) continue;
      save_point(*mp);
      mp->track_reference_frame = current_.index;
      local_points_.push_back(pid);
    }
  }
}

void Tracker::undo_local_map() {
  auto& undo = local_map_undo_;
  // Newest first: a point saved twice (a frame point that is also a local point) ends with its
  // first, untouched state.
  for (auto it = undo.points.rbegin(); it != undo.points.rend(); ++it) {
    map::MapPoint* mp = map_.point(it->id);
    if (mp == nullptr) continue;
    mp->visible = it->visible;
    mp->found = it->found;
    mp->last_frame_seen = it->last_frame_seen;
    mp->track_reference_frame = it->track_reference_frame;
  }
  for (auto it = undo.keyframe_marks.rbegin(); it != undo.keyframe_marks.rend(); ++it) {
    if (map::KeyFrame* kf = map_.keyframe(it->first)) kf->track_reference_frame = it->second;
  }
  reference_ = undo.reference;
  undo.keyframe_marks.clear();
  undo.points.clear();
}

bool Tracker::track_local_map(TrackStats& stats) {
  update_local_map();
  for (map::Id pid : current_.points) {
    map::MapPoint* mp = map_.point(pid);
    if (mp == nullptr) continue;
    ++mp->visible;
    mp->last_frame_seen = current_.index;
  }
  stats.n_local_matches = match_local_points(current_, local_points_, map_, kLocalMapRadius, 0.8F);
  optimise_pose();
  inliers_ = 0;
  int agreeing = 0;
  for (std::size_t i = 0; i < current_.points.size(); ++i) {
    map::MapPoint* mp = map_.point(current_.points[i]);
    if (mp == nullptr || current_.outlier[i]) continue;
    ++mp->found;
    // The points that carried the pose count towards tracking success; unverified points that
    // agree with it are evidence too, as in relocalisation, when the verified ones are few (a
    // young map whose view lies mostly outside the thermal camera's).
    if (!mp->unverified || current_.pose_from_unverified) {
      ++inliers_;
    } else {
      ++agreeing;
    }
  }
  stats.n_inliers = inliers_;
  return inliers_ >= kMinLocalInliers ||
         (inliers_ >= kMinInitialInliers && inliers_ + agreeing >= kMinAgreedInliers);
}

void Tracker::check_unverified_points(TrackStats& stats) {
  // A pose the unverified points helped to make judges them too: its robust optimisation
  // rejects the points that disagree with the majority, and without it a view whose thermal
  // part holds too few static points (people sitting in it) never verifies a point, so its
  // bundle adjustments never refine anything.
  for (std::size_t i = 0; i < current_.points.size(); ++i) {
    map::MapPoint* mp = map_.point(current_.points[i]);
    if (mp == nullptr || !mp->unverified) continue;
    ++stats.n_unverified_matches;
    if (current_.outlier[i]) {
      ++mp->inconsistent;
      continue;
    }
    ++stats.n_unverified_consistent;
    ++mp->consistent;
    if (mp->consistent >= kVerifyFrames &&
        mp->inconsistent * kConsistentPerInconsistent <= mp->consistent) {
      mp->unverified = false;
      ++stats.n_points_verified;
    }
  }
}

void Tracker::mark_unverified(map::Id point, std::size_t keypoint) {
  if (!current_.features.in_unknown(keypoint)) return;
  if (map::MapPoint* mp = map_.point(point)) mp->unverified = true;
}

bool Tracker::need_keyframe(TrackStats& stats) const {
  const map::KeyFrame* ref = map_.keyframe(reference_);
  if (ref == nullptr) return true;
  const std::size_t n_kf = map_.good_keyframes();
  // ORB-SLAM2 asks for 2 (3) observations with a depth-backed one counting twice; in
  // keyframes that is 1 (2).
  const std::size_t min_obs = n_kf <= 2 ? 1 : 2;
  // Verified points only, as in inliers_: under the geometric check the reference's unverified
  // points would otherwise ask for a keyframe at every frame.
  int ref_matches = 0;
  for (map::Id pid : ref->points) {
    const map::MapPoint* mp = map_.point(pid);
    if (mp != nullptr && !mp->unverified && mp->observations.size() >= min_obs) ++ref_matches;
  }
  int tracked_close = 0;
  int untracked_close = 0;
  for (std::size_t i = 0; i < current_.features.size(); ++i) {
    const double d = current_.features.depth[i];
    if (!(d > 0 && d < settings_.close_depth)) continue;
    if (current_.points[i] != map::kNone && !current_.outlier[i]) {
      ++tracked_close;
    } else {
      ++untracked_close;
    }
  }
  stats.n_reference_points = ref_matches;
  stats.n_close_tracked = tracked_close;
  stats.n_close_untracked = untracked_close;
  const bool need_close = tracked_close < 100 && untracked_close > 70;
  const double ref_ratio = n_kf < 2 ? 0.4 : 0.75;
  const long since = current_.index - last_keyframe_frame_;
  const bool c1a = since >= settings_.max_frames_between_keyframes;
  const MappingStatus mapping = mapping_status_ ? mapping_status_() : MappingStatus{};
  const bool c1b = since >= settings_.min_frames_between_keyframes && mapping.idle;
  const bool c1c = inliers_ < 0.25 * ref_matches || need_close;
  const bool c2 = (inliers_ < ref_ratio * ref_matches || need_close) && inliers_ > 15;
  if (!((c1a || c1b || c1c) && c2)) return false;
  // A busy local mapping takes a keyframe only into a short queue: the tracker never runs
  // ahead of it by more than that.
  return mapping.idle || mapping.queued < kMaxQueuedKeyframes;
}

void Tracker::create_keyframe() {
  drop_outliers();
  map::KeyFrame kf;
  kf.frame_index = current_.index;
  kf.timestamp = current_.timestamp;
  kf.cam_from_world = current_.cam_from_world;
  kf.features = current_.features;
  kf.points = current_.points;
  if (const map::KeyFrame* ref = map_.keyframe(reference_)) kf.map_id = ref->map_id;
  for (map::Id& pid : kf.points) {
    if (map_.point(pid) == nullptr) pid = map::kNone;
  }
  add_bow(kf);
  const long map_id = kf.map_id;
  const map::Id id = map_.add_keyframe(std::move(kf)).id;
  if (young_map_ >= 0 && map_id == young_map_) young_keyframes_.insert(id);
  // New points from depth: every close keypoint without a point, and at least the 100 nearest.
  std::vector<std::pair<double, std::size_t>> by_depth;
  for (std::size_t i = 0; i < current_.features.size(); ++i) {
    if (current_.features.depth[i] > 0) by_depth.emplace_back(current_.features.depth[i], i);
  }
  std::sort(by_depth.begin(), by_depth.end());
  int n_points = 0;
  for (const auto& [d, i] : by_depth) {
    if (current_.points[i] == map::kNone) {
      const map::KeyFrame* k = map_.keyframe(id);
      const auto& p = map_.add_point(k->unproject_world(i), id, i);
      current_.points[i] = p.id;
      mark_unverified(p.id, i);
    }
    ++n_points;
    if (d > settings_.close_depth && n_points > 100) break;
  }
  reference_ = id;
  last_keyframe_frame_ = current_.index;
}

}  // namespace rdh::tracking
