// The tracker (paper §2.2; ORB-SLAM2's Tracking design, our code). Per frame: ORB features on
// static pixels, then
//  - not initialised: the first frame with enough depth-backed keypoints becomes the first
//    keyframe, its keypoints with depth the first map points (T_c_w = identity);
//  - OK: motion-model tracking (constant velocity, the last frame's points matched by
//    projection), or reference-keyframe tracking (brute-force matching against the reference
//    keyframe, PnP RANSAC, pose optimisation) when that fails; then local-map tracking (the
//    points of the keyframes sharing points with the frame and their neighbours, matched by
//    projection, pose optimised again); then the keyframe decision;
//  - LOST: relocalisation every frame: with a vocabulary, the keyframe database's candidates
//    for the frame's bag of words (place recognition over the whole map), each tried by
//    BoW-guided matching, PnP RANSAC, pose optimisation and a projection search for more
//    matches (ORB-SLAM2's scheme, 50 inliers needed); without a vocabulary the newest
//    keyframes, by brute-force matching (src/tracking/relocalisation.cc). After
//    `relocalisation_frames` failed frames that each showed enough depth-backed keypoints to
//    start a map, the next such frame starts a new map
//    (ORB-SLAM3's atlas idea: RGB-D needs one frame): its keyframe's pose is the last tracked
//    pose moved on by the motion model across the gap, its parent the last keyframe, so the
//    trajectory has no hole beyond the lost frames. While the new map has fewer than 10
//    keyframes, each frame tracked in it is relocalised in the older maps too, and the first
//    that succeeds moves the new map rigidly into the older one (rejoin_older_map); later, loop
//    closing merges the two maps when it recognises a place of the old one
//    (rdh/loop/loop_closing.h).
// Pose optimisation is Ceres with Huber loss and chi-square rounds (rdh::optim::optimize_pose).
// A frame is tracked with 30 local-map inliers among the points that carried the pose, or with
// 10 of them when the unverified points that agree with the pose (geometric check) bring the
// count to 50.
// A frame's pose is stored relative to its reference keyframe, so the trajectory follows the
// keyframes' later optimisation.
#pragma once

#include "rdh/map/map.h"
#include "rdh/map/map_access.h"
#include "rdh/place/vocabulary.h"
#include "rdh/slam/settings.h"
#include "rdh/tracking/frame.h"
#include "rdh/tracking/tracking_codes.h"

#include <opencv2/core.hpp>

#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <set>
#include <utility>
#include <vector>

namespace rdh::tracking {

/// How one frame went.
struct TrackStats {
  TrackingState state = TrackingState::NotInitialized;
  bool keyframe = false;
  TrackingMethod method = TrackingMethod::None;
  int n_features = 0;
  int n_with_depth = 0;
  int n_initial_matches = 0;
  int n_local_matches = 0;
  int n_inliers = 0;
  /// Geometric check (settings geometric_check): matches of unverified points judged in this
  /// frame, those within the chi-square bound, and points verified by this frame.
  int n_unverified_matches = 0;
  int n_unverified_consistent = 0;
  int n_points_verified = 0;
  int n_keyframes = 0;
  int n_map_points = 0;
  /// Keyframe decision (tracked frames): the reference keyframe's verified points that enough
  /// keyframes observe (the inliers are compared with them), and the close keypoints tracked
  /// and not tracked.
  int n_reference_points = 0;
  int n_close_tracked = 0;
  int n_close_untracked = 0;
  /// Relocalisation (lost frames only): candidate keyframes from the place-recognition
  /// database (or the newest keyframes without a vocabulary), and the one that gave the pose
  /// (-1 when none).
  int n_place_candidates = 0;
  long relocalised_keyframe = -1;
  /// Milliseconds per stage.
  double ms_extract = 0.0;
  double ms_initial = 0.0;
  double ms_local_map = 0.0;
  double ms_keyframe = 0.0;
  double ms_mapping = 0.0;
  double ms_total = 0.0;
  /// CPU time of the calling thread, ms: unlike the wall-clock times above it does not grow
  /// while other processes hold the cores, so it estimates the time on an idle machine.
  double cpu_ms_extract = 0.0;
  double cpu_ms_mapping = 0.0;
  double cpu_ms_total = 0.0;
};

/// Local mapping as the keyframe decision sees it.
struct MappingStatus {
  bool idle = true;
  /// Keyframes waiting in its queue.
  std::size_t queued = 0;
};

/// A frame in the trajectory.
struct FrameRecord {
  double timestamp = 0.0;
  bool tracked = false;
  map::Id reference = map::kNone;
  map::Isometry cam_from_reference = map::Isometry::Identity();
};

/// The tracker. `on_keyframe` hands a new keyframe to local mapping (queue or schedule).
class Tracker {
 public:
  /// In the threaded mode `map_access` guards the map against the local-mapping thread:
  /// tracking holds it from matching to the keyframe decision, not during extraction.
  Tracker(const slam::SlamSettings& settings, map::Map& map,
          std::function<void(map::Id)> on_keyframe, map::MapAccess map_access);

  /// Track one frame: grey CV_8UC1, depth CV_32FC1 metres (0 = none), mask empty or CV_8UC1
  /// (non-zero = no features there: the mask also blocks pixels without colour, so
  /// `person_in_view` says whether the thermal mask found a person in the frame).
  TrackStats track(const cv::Mat& gray, const cv::Mat& depth, const cv::Mat& mask,
                   bool person_in_view, double timestamp);

  /// How the keyframe decision learns whether local mapping is idle and how many keyframes
  /// wait for it; without it local mapping counts as always idle.
  void set_mapping_status(std::function<MappingStatus()> status) {
    mapping_status_ = std::move(status);
  }

  /// The vocabulary for keyframe BoW vectors and relocalisation; set before the first frame
  /// (throws std::logic_error after), so every keyframe is in the database.
  void set_vocabulary(std::shared_ptr<const place::Vocabulary> vocabulary);

  /// Call with the map mutex held (or in synchronous mode).
  const std::vector<FrameRecord>& records() const { return records_; }
  TrackingState state() const { return state_; }
  /// The last frame given to track(): its keypoints, matches and outlier flags (the caller's
  /// thread only; the mapping thread never touches it).
  const Frame& current_frame() const { return current_; }

  // --- Tracking in a loaded map (map files) ---
  /// The place-recognition vocabulary (null without one).
  const std::shared_ptr<const place::Vocabulary>& vocabulary() const { return vocabulary_; }
  /// Start in a map that was loaded before the first frame: the tracker begins LOST (there is
  /// no last frame), so the first frames relocalise in the map instead of starting a new one.
  /// With `keep_mapping` false no keyframes are made: the loaded map stays as it is and the
  /// tracker only localises. Throws std::logic_error after the first frame or on an empty map.
  void start_in_loaded_map(bool keep_mapping);

 private:
  /// ORB features of the frame with their depths (and, under the geometric check, which lie on
  /// unknown pixels) into a fresh `current_`; returns the extraction's CPU-time correction.
  double extract_frame(const cv::Mat& gray, const cv::Mat& depth, const cv::Mat& mask,
                       double timestamp);
  /// Track `current_` in the map (motion model or reference keyframe, else relocalisation;
  /// then the local map) and decide on a keyframe; false when the frame is lost.
  bool track_in_map(TrackStats& stats);
  /// The frame's record (its pose relative to its reference keyframe) and the new state.
  void record_frame(bool ok, double timestamp);
  bool initialise();
  int depth_backed_keypoints() const;
  /// The current frame (its pose set) as a map's first keyframe, every depth-backed keypoint a
  /// point; `gap_parent` is the keyframe before a lost stretch (kNone for the first map).
  void make_map_keyframe(map::Id gap_parent, long map_id);
  /// Called once per frame whose relocalisation failed: true when this frame is one more than
  /// `relocalisation_frames` such frames that could each have started a map.
  bool may_start_new_map();
  void start_new_map(TrackStats& stats);
  bool track_motion_model(TrackStats& stats);
  bool track_reference_keyframe(TrackStats& stats);
  /// Relocalise in the keyframes of every map, `skipped` keyframes left out.
  bool relocalise(TrackStats& stats, const std::set<map::Id>& skipped = {});
  void forget_young_map();
  /// After the frame was tracked in a map started after a lost stretch and not yet joined to an
  /// older one: relocalise it in the older maps too. On success the newer map moves into the
  /// older map's world (the relocalised pose against the tracked one gives the transform) and
  /// the frame goes on in the older map's points. True when it did.
  bool rejoin_older_map(TrackStats& stats);
  bool relocalise_against(map::Id candidate, const place::FeatureVector& frame_features,
                          TrackStats& stats);
  /// Fill a new keyframe's BoW vector and direct index (no-op without a vocabulary).
  void add_bow(map::KeyFrame& keyframe) const;
  bool track_local_map(TrackStats& stats);
  /// Count each unverified point's match as consistent or not and verify points.
  void check_unverified_points(TrackStats& stats);
  /// Mark the points just made from keypoints the thermal camera did not see.
  void mark_unverified(map::Id point, std::size_t keypoint);
  /// The keyframe decision; writes what it weighed into `stats`.
  bool need_keyframe(TrackStats& stats) const;
  void create_keyframe();
  int optimise_pose();
  void drop_outliers();
  void update_local_map();
  /// Put back what the last local-map attempt changed (see LocalMapUndo).
  void undo_local_map();

  slam::SlamSettings settings_;
  map::Map& map_;
  std::function<void(map::Id)> on_keyframe_;
  map::MapAccess map_access_;
  std::function<MappingStatus()> mapping_status_;
  std::shared_ptr<const place::Vocabulary> vocabulary_;
  TrackingState state_ = TrackingState::NotInitialized;
  Frame current_;
  Frame last_;
  map::Isometry last_from_reference_ = map::Isometry::Identity();
  map::Id last_reference_ = map::kNone;
  map::Isometry velocity_ = map::Isometry::Identity();
  bool has_velocity_ = false;
  /// The latest run of consecutive tracked frames (index, pose), a few: a new map is chained to
  /// the last of them with their mean motion.
  std::deque<std::pair<long, map::Isometry>> recent_poses_;
  long last_tracked_index_ = -1;
  int failed_relocalisations_ = 0;
  long next_map_id_ = 1;
  /// The map started after the last lost stretch while no older map has taken it in (-1 when
  /// there is none).
  long young_map_ = -1;
  /// The keyframes the tracker made in the young map (some may have been culled since).
  std::set<map::Id> young_keyframes_;
  map::Id reference_ = map::kNone;
  long last_keyframe_frame_ = 0;
  /// Frame index of the current map's first keyframe.
  long map_start_frame_ = 0;
  /// The thermal mask has found a person in a frame of the current map.
  bool person_seen_in_map_ = false;
  long next_index_ = 0;
  int inliers_ = 0;
  std::vector<map::Id> local_keyframes_;
  std::vector<map::Id> local_points_;
  /// What a local-map attempt changes outside the frame, saved as it was before: the
  /// reference keyframe, the keyframes' and points' per-frame marks and the points' visible
  /// and found counters. A failed attempt that the reference keyframe retries is undone, so
  /// the points' found ratio (which local mapping culls by) counts only the accepted pose, and
  /// the retry's local map is not cut short by the failed attempt's marks.
  struct LocalMapUndo {
    struct Point {
      map::Id id = map::kNone;
      int visible = 0;
      int found = 0;
      long last_frame_seen = -1;
      long track_reference_frame = -1;
    };
    map::Id reference = map::kNone;
    std::vector<std::pair<map::Id, long>> keyframe_marks;
    std::vector<Point> points;
  };
  LocalMapUndo local_map_undo_;
  std::vector<FrameRecord> records_;
  /// Localisation only (a loaded map kept fixed): no keyframes.
  bool localisation_only_ = false;
};

}  // namespace rdh::tracking
