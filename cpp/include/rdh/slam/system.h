// The SLAM core as one object: the map, the tracker and local mapping. In deterministic mode
// local mapping runs synchronously inside track(), so the same frames give the same trajectory
// on every run: a keyframe is processed `mapping_delay_frames` frames after it was made, at the
// start of that frame's track(), and until then the keyframe decision sees local mapping busy,
// as it sees the threaded mode's while that works (the same algorithm on a fixed schedule).
// Otherwise local mapping has its own thread, fed by a queue of keyframe ids; the map is guarded by
// one private mutex that tracking holds from matching to the keyframe decision (not during ORB
// extraction) and local mapping holds while it processes a keyframe, except while its bundle
// adjustment solves (on copies), which a new keyframe interrupts. While local mapping is busy the
// tracker adds keyframes only up to a short queue (see Tracker::need_keyframe). finish() waits for
// the queue to drain; an exception in the mapping thread is rethrown by the next track() or
// finish().
#pragma once

#include "rdh/loop/loop_closing.h"
#include "rdh/map/map.h"
#include "rdh/mapping/local_mapping.h"
#include "rdh/slam/settings.h"
#include "rdh/slam/work_queue.h"
#include "rdh/tracking/tracker.h"

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include <atomic>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace rdh::slam {

/// A pose of the trajectory.
struct TrajectoryPose {
  double timestamp = 0.0;
  bool tracked = false;
  map::Isometry cam_from_world = map::Isometry::Identity();
};

/// One keypoint of a tracked frame and its use.
struct KeypointUse {
  float x = 0.0F;
  float y = 0.0F;
  int level = 0;
  /// Matched to a map point...
  bool matched = false;
  /// ... and kept by the pose optimisation.
  bool inlier = false;
};

/// A map point as a viewer shows it.
struct MapPointView {
  Eigen::Vector3f position = Eigen::Vector3f::Zero();
  /// Still under the geometric check (map.h): it steers nothing yet.
  bool unverified = false;
  /// Keyframes that observe it.
  int observations = 0;
};

/// The system.
class System {
 public:
  explicit System(const SlamSettings& settings);
  ~System();
  System(const System&) = delete;
  System& operator=(const System&) = delete;

  /// The vocabulary for place recognition (relocalisation); before the first frame.
  void set_vocabulary(std::shared_ptr<const place::Vocabulary> vocabulary) {
    tracker_.set_vocabulary(std::move(vocabulary));
  }

  /// Wait until local mapping has processed every keyframe (in deterministic mode: process the
  /// keyframes still waiting for their frame).
  void finish();

  /// See tracking::Tracker::track.
  tracking::TrackStats track(const cv::Mat& gray, const cv::Mat& depth, const cv::Mat& mask,
                             bool person_in_view, double timestamp);

  /// The keypoints of the last frame given to track() and what tracking made of each.
  std::vector<KeypointUse> last_frame_keypoints() const;
  /// The pose tracking gave the last frame given to track() (before any later optimisation);
  /// `tracked` is false when that frame was not tracked.
  TrajectoryPose last_frame_pose() const;
  /// The map points now in the map, in id order.
  std::vector<MapPointView> map_points() const;

  /// Every frame given to track(), with its latest pose when it was tracked.
  std::vector<TrajectoryPose> camera_trajectory() const;
  /// The keyframes still in the map, in creation order, with their optimised poses.
  std::vector<TrajectoryPose> keyframe_trajectory() const;
  mapping::MappingStats mapping_stats() const;
  /// Every local bundle adjustment so far.
  std::vector<mapping::LocalBaRecord> local_ba_records() const;
  /// Loop closing (configure before the first frame; events and counters any time).
  loop::LoopClosing& loop_closing() { return loop_; }
  const loop::LoopClosing& loop_closing() const { return loop_; }

  // --- Map files (rdh/map/map_io.h; defined in system_map_io.cc) ---
  /// The map as map-file bytes, after local mapping has caught up.
  std::vector<std::uint8_t> save_map();
  /// Load map-file bytes (`name`: the file, for errors) before the first frame, after
  /// set_vocabulary: the tracker starts LOST and relocalises in the loaded map. Without
  /// `keep_mapping` the map stays fixed (localisation only: no keyframes).
  void load_map(const std::uint8_t* data, std::size_t size, const std::string& name,
                bool keep_mapping);

 private:
  /// A keyframe waiting for the deterministic schedule.
  struct ScheduledKeyframe {
    map::Id keyframe = map::kNone;
    /// The frame (count of track() calls) at whose start it is processed.
    long due_frame = 0;
  };
  struct MappingTime {
    double ms = 0.0;
    double cpu_ms = 0.0;
  };

  bool threaded() const { return settings_.run_mode() == RunMode::Threaded; }
  /// Deterministic mode: local mapping and loop detection of one keyframe, now.
  void process_now(map::Id keyframe);
  void schedule(map::Id keyframe);
  /// A scheduled keyframe is due by `frame` (any of them with `frame` < 0).
  bool mapping_due(long frame) const;
  /// Processes the scheduled keyframes due by `frame` (all of them with `frame` < 0).
  MappingTime process_due(long frame);
  /// Threaded mode: local mapping and loop submission of one keyframe, on the mapping thread.
  void map_keyframe(map::Id keyframe);
  /// The map mutex, locked by the stages in the threaded mode only.
  map::MapAccess map_access() { return map::MapAccess(map_mutex_, settings_.run_mode()); }

  SlamSettings settings_;
  map::Map map_;
  mapping::LocalMapping mapping_;
  mutable std::mutex map_mutex_;
  tracking::Tracker tracker_;
  loop::LoopClosing loop_;
  /// Raised by a keyframe pushed while local mapping works: its bundle adjustment stops early.
  std::atomic<bool> abort_ba_{false};
  /// Deterministic mode: the keyframes waiting for their frame.
  std::deque<ScheduledKeyframe> scheduled_;
  long frames_tracked_ = 0;
  /// Threaded mode: the local-mapping thread and its keyframes. Last, so its thread stops
  /// before the members it uses go.
  std::optional<WorkQueue<map::Id>> mapping_queue_;
};

}  // namespace rdh::slam
