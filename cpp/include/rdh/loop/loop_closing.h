// Loop closing (paper §3.1; ORB-SLAM2's LoopClosing design in SE(3), our code), run on each
// keyframe local mapping has processed:
//  1. detection: consistent BoW candidates (rdh/loop/loop_detector.h), at least
//     `min_keyframes_between` keyframes after the last loop;
//  2. the loop transform: BoW-guided matches of the keyframe's keypoints to a candidate's map
//     points, SE(3) RANSAC on their 3D-3D pairs (rdh/loop/se3_ransac.h), then the candidate's
//     and its covisible keyframes' points matched by projection and the pose optimised against
//     them (Ceres), `min_inliers` inliers needed;
//  3. correction: the keyframe and its covisible keyframes move rigidly to the loop pose with
//     their points; the matched points and the loop side's points projected into them are fused
//     (duplicates replaced by the older loop-side point); covisibility is updated, and the new
//     edges across the loop become loop edges;
//  4. pose-graph optimisation of the essential graph (spanning tree, loop edges, covisibility
//     edges of >= 100 shared points; rdh/loop/pose_graph.h), the loop keyframe fixed; every
//     point follows its reference keyframe. A spanning-tree edge across a lost stretch (the
//     tracker's new map, KeyFrame::bridges_gap) weighs little, so a loop between two maps
//     moves the newer map onto the older rather than bending either; the two then are one.
//     When the loop's correction is small against the path walked since the loop keyframe,
//     the chained gaps on that path were nearly right: they weigh by their length instead, the
//     correction bends the whole graph, and every map the path crossed becomes one;
//  5. global bundle adjustment of all keyframes and points (rdh/loop/global_ba.h), first
//     keyframe (and each unmerged map's first) fixed; keyframes and points made while it ran
//     follow their parent / reference keyframe's correction.
// Deterministic mode: everything runs inside submit(). Threaded mode: submit() queues the
// keyframe for the loop thread, which holds the map mutex while it detects and corrects; global BA
// solves in its own thread on a copy without the mutex and is interrupted (its result dropped) when
// a new loop is found or the system shuts down.
#pragma once

#include "rdh/loop/global_ba.h"
#include "rdh/loop/loop_detector.h"
#include "rdh/map/map.h"
#include "rdh/map/map_access.h"
#include "rdh/slam/settings.h"
#include "rdh/slam/work_queue.h"

#include <atomic>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace rdh::loop {

/// Settings, set by configure() from Rust's LoopClosingSettings (src/slam/system/loop_closing.rs),
/// which holds the defaults (ORB-SLAM2's values); unconfigured, loop closing is off.
struct LoopSettings {
  bool enabled = false;
  bool global_bundle_adjustment = false;
  int min_consistency = 1;
  int min_keyframes_between = 0;
  int min_bow_matches = 0;
  int min_inliers = 0;
};

/// One closed loop, for run.json.
struct LoopEvent {
  /// The detecting keyframe: its tracked-frame index and timestamp.
  long frame_index = 0;
  double timestamp = 0.0;
  map::Id keyframe = map::kNone;
  map::Id loop_keyframe = map::kNone;
  long loop_frame_index = 0;
  int bow_matches = 0;
  int ransac_inliers = 0;
  int inliers = 0;
  /// How far the keyframe moved: camera-centre distance (m) and rotation angle (deg).
  double correction_m = 0.0;
  double correction_deg = 0.0;
  int points_fused = 0;
  int loop_edges = 0;
  int graph_keyframes = 0;
  int graph_edges = 0;
  bool global_ba_done = false;
  /// The loop joined two maps (the tracker had started a new one after a lost stretch).
  bool merged_maps = false;
  /// The loop found the poses chained across the lost stretches nearly right, so the gap edges
  /// bent with the rest of the graph instead of taking the whole correction.
  bool gap_trusted = false;
  /// Maps the loop joined to the oldest one it touched (0 within one map).
  int maps_joined = 0;
  double ms_correction = 0.0;
  double ms_global_ba = 0.0;
};

/// Counters.
struct LoopStats {
  long keyframes_checked = 0;
  long consistent_candidates = 0;
  /// Candidates rejected by the geometric check (the sum of the three stages below).
  long transform_rejected = 0;
  /// Rejected with fewer BoW matches than LoopClosing.minBowMatches.
  long rejected_bow = 0;
  /// Rejected because SE(3) RANSAC found no pose.
  long rejected_ransac = 0;
  /// Rejected with fewer inliers than LoopClosing.minInliers after the projection search and
  /// pose optimisation.
  long rejected_inliers = 0;
  /// Most BoW matches / RANSAC inliers / refined inliers of any rejected candidate (how close
  /// the rejections came to the thresholds).
  int best_rejected_bow = 0;
  int best_rejected_ransac = 0;
  int best_rejected_inliers = 0;
  long loops_closed = 0;
  long global_bas = 0;
  long global_bas_interrupted = 0;
};

/// A verified loop: the candidate, the keyframe's corrected pose and its matched points.
struct LoopMatch {
  map::Id loop_keyframe = map::kNone;
  map::Isometry cam_from_world = map::Isometry::Identity();
  /// Loop-side point per keypoint of the keyframe (kNone when none).
  std::vector<map::Id> points;
  int bow_matches = 0;
  int ransac_inliers = 0;
  int inliers = 0;
};

/// The loop closer.
class LoopClosing {
 public:
  /// In the threaded mode of `map_access` the loop thread starts; in the deterministic one
  /// submit() runs everything.
  LoopClosing(const slam::SlamSettings& settings, map::Map& map, map::MapAccess map_access);
  ~LoopClosing();
  LoopClosing(const LoopClosing&) = delete;
  LoopClosing& operator=(const LoopClosing&) = delete;

  /// Before the first keyframe. Throws std::invalid_argument for bad values.
  void configure(const LoopSettings& settings);
  /// A keyframe local mapping has processed. Deterministic mode: detection, correction and
  /// global BA run now, on the caller's thread (nothing is locked in that mode). Threaded mode:
  /// the keyframe is queued for the loop thread, which waits for the map mutex itself, so a
  /// caller holding it only delays that work.
  void submit(map::Id keyframe);
  /// Wait for the queue and a running global BA; rethrows an error of the loop thread.
  void finish();
  std::vector<LoopEvent> events() const;
  LoopStats stats() const;

 private:
  /// Detection and correction of one keyframe (map mutex held).
  void process(map::Id keyframe);
  /// Steps 2 (src/loop/loop_transform.cc), 3 and 4 (src/loop/loop_correction.cc).
  bool compute_loop(map::Id keyframe, const std::vector<map::Id>& candidates, LoopMatch& match);
  void correct_loop(map::Id keyframe, const LoopMatch& match, LoopEvent& event);
  void optimise_essential_graph(map::Id current, map::Id loop_keyframe,
                                const std::map<map::Id, map::Isometry>& uncorrected,
                                const std::map<map::Id, std::set<map::Id>>& loop_connections,
                                bool trust_gaps, LoopEvent& event);
  /// The loop joined two maps: the later one's keyframes take the earlier one's number.
  void merge_maps(long kept, long merged);
  /// Which stage of the geometric check rejected a candidate.
  enum class RejectStage { Bow, Ransac, Inliers };
  /// Count a rejected candidate with the numbers it reached (0 for stages it never reached).
  void count_rejected(RejectStage stage, int bow, int ransac, int inliers);
  void run_global_ba(std::size_t event_index);
  void stop_global_ba();

  slam::SlamSettings settings_;
  LoopSettings loop_settings_;
  map::Map& map_;
  map::MapAccess map_access_;
  LoopDetector detector_;
  map::Id last_loop_keyframe_ = map::kNone;
  /// Loop edges of every closed loop (kept for later pose graphs).
  std::vector<std::pair<map::Id, map::Id>> loop_edges_;

  /// Guards events_, stats_ and global_ba_error_, which other threads read.
  mutable std::mutex state_mutex_;
  std::vector<LoopEvent> events_;
  LoopStats stats_;
  /// The first failure of a global-BA thread.
  std::string global_ba_error_;
  std::atomic<bool> abort_global_ba_{false};
  std::thread global_ba_thread_;
  /// Threaded mode: the loop thread and its keyframes.
  std::optional<slam::WorkQueue<map::Id>> queue_;
};

}  // namespace rdh::loop
