// Local mapping (paper §3.1; ORB-SLAM2's LocalMapping design, our code), run on each new
// keyframe: insert it (observations of the points tracking matched, covisibility edges),
// cull recent points that tracking rarely finds, fuse duplicated points with the neighbours,
// local bundle adjustment (Ceres: the keyframe and its strongest covisible keyframes and their
// points move, the strongest other observers of those points are fixed; see
// local_bundle_adjustment.cc), and cull keyframes whose points are seen by at least three other
// keyframes. When another keyframe already waits, the local BA is left to it (ORB-SLAM2's
// mapping thread skips it then too): its window covers this one, and a mapping stage that has
// fallen behind would otherwise fall further behind. New points come from depth, made by the
// tracker when it creates the keyframe (RGB-D: every close keypoint), and from the keyframe's
// other keypoints matched in its neighbours (rdh/mapping/triangulation.h).
#pragma once

#include "rdh/map/map.h"
#include "rdh/optim/bundle_adjustment.h"
#include "rdh/slam/settings.h"

#include <atomic>
#include <cstdint>
#include <functional>
#include <mutex>
#include <utility>
#include <vector>

namespace rdh::mapping {

/// One local bundle adjustment, for run.json.
struct LocalBaRecord {
  map::Id keyframe = map::kNone;
  /// Tracked-frame index of the keyframe.
  long frame_index = 0;
  /// Keyframes whose poses moved (the new one included), and fixed observers.
  int window = 0;
  int fixed = 0;
  int points = 0;
  int observations = 0;
  /// Wall time of gathering, solving and writing back, ms.
  double ms = 0.0;
  /// Stopped early because a new keyframe arrived (threaded mode).
  bool aborted = false;
  /// Dropped because a loop correction moved the map during the solve (threaded mode).
  bool discarded = false;
};

/// A local BA window as plain data: keyframes (free ones first), points and observations.
struct LocalBaProblem {
  std::vector<map::Id> keyframes;
  std::vector<optim::BaPose> poses;
  std::vector<map::Id> points;
  std::vector<Eigen::Vector3d> positions;
  std::vector<optim::BaObservation> observations;
  /// (point, keyframe) of each observation.
  std::vector<std::pair<map::Id, map::Id>> observation_ids;
  std::size_t n_window = 0;
  std::size_t n_fixed = 0;
};

/// Counters of what local mapping did, for run.json.
struct MappingStats {
  long keyframes_processed = 0;
  long points_culled = 0;
  long points_fused = 0;
  /// New points from keypoints matched in a neighbour: triangulated, or placed by the depth of
  /// the keypoint whose depth gives more parallax than the two rays.
  long points_triangulated = 0;
  long points_from_matched_depth = 0;
  long keyframes_culled = 0;
  /// Keyframes mapped while another waited: their local BA was left to the next one, as a
  /// mapping thread that has fallen behind does.
  long keyframes_hurried = 0;
  long bundle_adjustments = 0;
  long bundle_adjustment_failures = 0;
  long ba_outliers_removed = 0;
  double ms_bundle_adjustment = 0.0;
};

/// Local mapping over a map it shares with the tracker (synchronous calls).
class LocalMapping {
 public:
  LocalMapping(const slam::SlamSettings& settings, map::Map& map);

  /// Run every stage for a new keyframe. `lock` (threaded mode) holds the map mutex; it is
  /// released while the bundle adjustment solves.
  void process(map::Id keyframe, std::unique_lock<std::mutex>* lock = nullptr);

  /// Raised by the owner when a new keyframe waits (threaded mode): the running bundle
  /// adjustment stops after its current iteration and keeps what it reached.
  void set_abort_flag(const std::atomic<bool>* abort) { abort_ = abort; }

  /// Asked between stages: true when another keyframe waits to be mapped (both modes; in
  /// deterministic mode the schedule's queue answers, so the answer is the same every run).
  void set_keyframes_waiting(std::function<bool()> waiting) { waiting_ = std::move(waiting); }

  const MappingStats& stats() const { return stats_; }
  const std::vector<LocalBaRecord>& ba_records() const { return ba_records_; }

 private:
  void insert_keyframe(map::Id keyframe);
  void cull_recent_points(map::Id keyframe);
  void create_points_by_matching(map::Id keyframe);
  void fuse_with_neighbours(map::Id keyframe);
  LocalBaProblem gather_local_ba(map::Id keyframe) const;
  void local_bundle_adjustment(map::Id keyframe, std::unique_lock<std::mutex>* lock);
  void cull_keyframes(map::Id keyframe);

  slam::SlamSettings settings_;
  map::Map& map_;
  std::vector<map::Id> recent_points_;
  MappingStats stats_;
  std::vector<LocalBaRecord> ba_records_;
  const std::atomic<bool>* abort_ = nullptr;
  std::function<bool()> waiting_;
};

}  // namespace rdh::mapping
