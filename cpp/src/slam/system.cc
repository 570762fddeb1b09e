#include "rdh/slam/system.h"

#include <stdexcept>

namespace rdh::slam {

System::System(const SlamSettings& settings)
    : settings_(settings),
      mapping_(settings_, map_),
      tracker_(
          settings_, map_,
          [this](map::Id kf) {
            if (mapping_queue_) {
              mapping_queue_->push(kf);
            } else {
              mapping_.process(kf);
              loop_.submit(kf);
            }
          },
          map_access()),
      loop_(settings_, map_, map_access()) {
  if (!settings_.deterministic) {
    tracker_.set_mapping_status([this] {
      const QueueStatus s = mapping_queue_->status();
      return tracking::MappingStatus{s.queued == 0 && !s.busy, s.queued};
    });
    mapping_.set_abort_flag(&abort_ba_);
    // The new keyframe matters more than polishing the previous window.
    mapping_queue_ = std::make_unique<WorkQueue<map::Id>>([this](map::Id kf) { map_keyframe(kf); },
                                                          PendingOnStop::Handle, &abort_ba_);
  }
}

System::~System() { mapping_queue_.reset(); }

void System::map_keyframe(map::Id keyframe) {
  std::unique_lock<std::mutex> map_lock(map_mutex_);
  mapping_.process(keyframe, &map_lock);
  map_lock.unlock();
  loop_.submit(keyframe);
}

void System::rethrow_mapping_error() const {
  if (mapping_queue_) rethrow_with_context(mapping_queue_->error(), "local mapping: ");
}

void System::finish() {
  if (mapping_queue_) {
    mapping_queue_->wait_idle();
    rethrow_mapping_error();
  }
  loop_.finish();
}

tracking::TrackStats System::track(const cv::Mat& gray, const cv::Mat& depth, const cv::Mat& mask,
                                   double timestamp) {
  rethrow_mapping_error();
  return tracker_.track(gray, depth, mask, timestamp);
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
