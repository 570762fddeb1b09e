#include "rdh/slam/system.h"

#include "rdh/slam/thread_cpu.h"

#include <algorithm>
#include <chrono>
#include <stdexcept>

namespace rdh::slam {

System::System(const SlamSettings& settings)
    : settings_(settings),
      mapping_(settings_, map_),
      tracker_(
          settings_, map_,
          [this](map::Id kf) {
            if (threaded()) {
              mapping_queue_->push(kf);
            } else {
              schedule(kf);
            }
          },
          map_access()),
      loop_(settings_, map_, map_access()) {
  if (!threaded()) {
    mapping_.set_keyframes_waiting([this] { return !scheduled_.empty(); });
    tracker_.set_mapping_status([this] {
      return tracking::MappingStatus{scheduled_.empty(),
                                     scheduled_.empty() ? 0 : scheduled_.size() - 1};
    });
    return;
  }
  // A keyframe pushed while local mapping works interrupts its bundle adjustment: the new
  // keyframe matters more than polishing the previous window.
  mapping_queue_.emplace(
      "local mapping", [this](map::Id kf) { map_keyframe(kf); }, &abort_ba_);
  tracker_.set_mapping_status([this] {
    const auto state = mapping_queue_->state();
    return tracking::MappingStatus{state.idle, state.waiting};
  });
  mapping_.set_abort_flag(&abort_ba_);
  mapping_.set_keyframes_waiting([this] { return !mapping_queue_->empty(); });
}

System::~System() {
  // The mapping thread feeds loop closing: it stops first.
  mapping_queue_.reset();
}

void System::process_now(map::Id keyframe) {
  mapping_.process(keyframe);
  loop_.submit(keyframe);
}

void System::schedule(map::Id keyframe) {
  if (settings_.mapping_delay_frames == 0) {
    process_now(keyframe);
    return;
  }
  // One keyframe at a time, as one mapping thread works: the next starts when the last ends.
  const long start =
      scheduled_.empty() ? frames_tracked_ : std::max(frames_tracked_, scheduled_.back().due_frame);
  scheduled_.push_back({keyframe, start + settings_.mapping_delay_frames});
}

bool System::mapping_due(long frame) const {
  return !scheduled_.empty() && (frame < 0 || scheduled_.front().due_frame <= frame);
}

System::MappingTime System::process_due(long frame) {
  MappingTime time;
  if (!mapping_due(frame)) return time;
  const auto t0 = std::chrono::steady_clock::now();
  const double cpu0 = thread_cpu_ms();
  while (mapping_due(frame)) {
    const map::Id kf = scheduled_.front().keyframe;
    scheduled_.pop_front();
    process_now(kf);
  }
  time.ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  time.cpu_ms = thread_cpu_ms() - cpu0;
  return time;
}

void System::map_keyframe(map::Id keyframe) {
  std::unique_lock<std::mutex> map_lock(map_mutex_);
  mapping_.process(keyframe, &map_lock);
  // Released first, so the loop thread can start on the keyframe at once.
  map_lock.unlock();
  loop_.submit(keyframe);
}

void System::finish() {
  if (!threaded()) {
    process_due(-1);
    loop_.finish();
    return;
  }
  mapping_queue_->wait_idle();
  mapping_queue_->rethrow_error();
  loop_.finish();
}

tracking::TrackStats System::track(const cv::Mat& gray, const cv::Mat& depth, const cv::Mat& mask,
                                   bool person_in_view, double timestamp) {
  if (threaded()) mapping_queue_->rethrow_error();
  const MappingTime mapping = process_due(frames_tracked_);
  tracking::TrackStats stats = tracker_.track(gray, depth, mask, person_in_view, timestamp);
  ++frames_tracked_;
  stats.ms_mapping += mapping.ms;
  stats.cpu_ms_mapping += mapping.cpu_ms;
  stats.ms_total += mapping.ms;
  stats.cpu_ms_total += mapping.cpu_ms;
  return stats;
}

std::vector<KeypointUse> System::last_frame_keypoints() const {
  const tracking::Frame& f = tracker_.current_frame();
  std::vector<KeypointUse> out;
  out.reserve(f.features.size());
  for (std::size_t i = 0; i < f.features.size(); ++i) {
    KeypointUse k;
    k.x = f.features.keys[i].x;
    k.y = f.features.keys[i].y;
    k.level = f.features.keys[i].level;
    k.matched = i < f.points.size() && f.points[i] != map::kNone;
    k.inlier = k.matched && !(i < f.outlier.size() && f.outlier[i]);
    out.push_back(k);
  }
  return out;
}

TrajectoryPose System::last_frame_pose() const {
  // The current frame belongs to the tracker, which only the caller's thread runs.
  const tracking::Frame& f = tracker_.current_frame();
  TrajectoryPose p;
  p.timestamp = f.timestamp;
  p.tracked = tracker_.state() == tracking::TrackingState::Ok;
  if (p.tracked) p.cam_from_world = f.cam_from_world;
  return p;
}

std::vector<MapPointView> System::map_points() const {
  std::lock_guard<std::mutex> lock(map_mutex_);
  std::vector<MapPointView> out;
  out.reserve(map_.points().size());
  for (const auto& [id, point] : map_.points()) {
    MapPointView v;
    v.position = point.position.cast<float>();
    v.unverified = point.unverified;
    v.observations = static_cast<int>(point.observations.size());
    out.push_back(v);
  }
  return out;
}

mapping::MappingStats System::mapping_stats() const {
  std::lock_guard<std::mutex> lock(map_mutex_);
  return mapping_.stats();
}

std::vector<mapping::LocalBaRecord> System::local_ba_records() const {
  std::lock_guard<std::mutex> lock(map_mutex_);
  return mapping_.ba_records();
}

std::vector<TrajectoryPose> System::camera_trajectory() const {
  std::lock_guard<std::mutex> lock(map_mutex_);
  std::vector<TrajectoryPose> out;
  for (const auto& r : tracker_.records()) {
    TrajectoryPose p;
    p.timestamp = r.timestamp;
    p.tracked = r.tracked && map_.keyframe(r.reference) != nullptr;
    if (p.tracked) p.cam_from_world = r.cam_from_reference * map_.keyframe_pose(r.reference);
    out.push_back(p);
  }
  return out;
}

std::vector<TrajectoryPose> System::keyframe_trajectory() const {
  std::lock_guard<std::mutex> lock(map_mutex_);
  std::vector<TrajectoryPose> out;
  for (const auto& [id, kf] : map_.keyframes()) {
    if (kf.bad) continue;
    TrajectoryPose p;
    p.timestamp = kf.timestamp;
    p.tracked = true;
    p.cam_from_world = kf.cam_from_world;
    out.push_back(p);
  }
  return out;
}

}  // namespace rdh::slam
