#include "rdh/ffi/system.h"

#include "convert.h"
#include "rdh/ffi/guard.h"
#include "rdh/ffi/place.h"
#include "rdh/map/se3.h"
#include "rdh/slam/system.h"
#include "rdhslam/src/ffi.rs.h"

#include <stdexcept>
#include <string>

namespace rdh::ffi {
namespace {

SlamPose to_pose(const rdh::slam::TrajectoryPose& p) {
  SlamPose out;
  out.timestamp = p.timestamp;
  out.tracked = p.tracked;
  out.cam_from_world = from_pose(rdh::map::to_pose_vector(p.cam_from_world));
  return out;
}

}  // namespace

SlamSystem::SlamSystem(const SlamSettings& settings)
    : impl_(std::make_unique<rdh::slam::System>(to_settings(settings))),
      width_(settings.width),
      height_(settings.height) {}

SlamSystem::~SlamSystem() = default;

SlamFrameStats SlamSystem::track(rust::Slice<const std::uint8_t> gray,
                                 rust::Slice<const float> depth,
                                 rust::Slice<const std::uint8_t> mask, bool person_in_view,
                                 double timestamp) {
  return guarded("SlamSystem::track", [&] {
    const std::size_t n = static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_);
    if (gray.size() != n || depth.size() != n || (!mask.empty() && mask.size() != n)) {
      throw std::invalid_argument(
          "SlamSystem::track: images must be " + std::to_string(width_) + "x" +
          std::to_string(height_) + " (grey " + std::to_string(gray.size()) + ", depth " +
          std::to_string(depth.size()) + ", mask " + std::to_string(mask.size()) + " values)");
    }
    // The Mats wrap the Rust buffers; the core only reads them.
    const cv::Mat g(height_, width_, CV_8UC1, const_cast<std::uint8_t*>(gray.data()));
    const cv::Mat d(height_, width_, CV_32FC1, const_cast<float*>(depth.data()));
    cv::Mat m;
    if (!mask.empty())
      m = cv::Mat(height_, width_, CV_8UC1, const_cast<std::uint8_t*>(mask.data()));
    const auto s = impl_->track(g, d, m, person_in_view, timestamp);
    SlamFrameStats out;
    out.state = s.state;
    out.keyframe = s.keyframe;
    out.method = s.method;
    out.n_features = s.n_features;
    out.n_with_depth = s.n_with_depth;
    out.n_initial_matches = s.n_initial_matches;
    out.n_local_matches = s.n_local_matches;
    out.n_inliers = s.n_inliers;
    out.n_unverified_matches = s.n_unverified_matches;
    out.n_unverified_consistent = s.n_unverified_consistent;
    out.n_points_verified = s.n_points_verified;
    out.n_keyframes = s.n_keyframes;
    out.n_map_points = s.n_map_points;
    out.n_reference_points = s.n_reference_points;
    out.n_close_tracked = s.n_close_tracked;
    out.n_close_untracked = s.n_close_untracked;
    out.n_place_candidates = s.n_place_candidates;
    out.relocalised_keyframe = s.relocalised_keyframe;
    out.ms_extract = s.ms_extract;
    out.ms_initial = s.ms_initial;
    out.ms_local_map = s.ms_local_map;
    out.ms_keyframe = s.ms_keyframe;
    out.ms_mapping = s.ms_mapping;
    out.ms_total = s.ms_total;
    out.cpu_ms_extract = s.cpu_ms_extract;
    out.cpu_ms_mapping = s.cpu_ms_mapping;
    out.cpu_ms_total = s.cpu_ms_total;
    return out;
  });
}

void SlamSystem::set_vocabulary(const Vocabulary& vocabulary) {
  guarded("SlamSystem::set_vocabulary", [&] { impl_->set_vocabulary(vocabulary.shared()); });
}

void SlamSystem::finish() {
  guarded("SlamSystem::finish", [&] { impl_->finish(); });
}

rust::Vec<SlamPose> SlamSystem::camera_trajectory() const {
  rust::Vec<SlamPose> out;
  for (const auto& p : impl_->camera_trajectory()) out.push_back(to_pose(p));
  return out;
}

rust::Vec<SlamPose> SlamSystem::keyframe_trajectory() const {
  rust::Vec<SlamPose> out;
  for (const auto& p : impl_->keyframe_trajectory()) out.push_back(to_pose(p));
  return out;
}

rust::Vec<TrackedKeypoint> SlamSystem::last_frame_keypoints() const {
  rust::Vec<TrackedKeypoint> out;
  for (const auto& k : impl_->last_frame_keypoints()) {
    out.push_back(TrackedKeypoint{k.x, k.y, k.level, k.matched, k.inlier});
  }
  return out;
}

SlamPose SlamSystem::last_frame_pose() const { return to_pose(impl_->last_frame_pose()); }

rust::Vec<SlamMapPoint> SlamSystem::map_points() const {
  return guarded("SlamSystem::map_points", [&] {
    rust::Vec<SlamMapPoint> out;
    const auto points = impl_->map_points();
    out.reserve(points.size());
    for (const auto& p : points) {
      out.push_back(SlamMapPoint{p.position.x(), p.position.y(), p.position.z(), p.unverified,
                                 p.observations});
    }
    return out;
  });
}

MappingCounters SlamSystem::mapping_counters() const {
  const auto& s = impl_->mapping_stats();
  MappingCounters out;
  out.keyframes_processed = s.keyframes_processed;
  out.points_culled = s.points_culled;
  out.points_fused = s.points_fused;
  out.points_triangulated = s.points_triangulated;
  out.points_from_matched_depth = s.points_from_matched_depth;
  out.keyframes_culled = s.keyframes_culled;
  out.keyframes_hurried = s.keyframes_hurried;
  out.bundle_adjustments = s.bundle_adjustments;
  out.bundle_adjustment_failures = s.bundle_adjustment_failures;
  out.ba_outliers_removed = s.ba_outliers_removed;
  out.ms_bundle_adjustment = s.ms_bundle_adjustment;
  return out;
}

rust::Vec<LocalBaRecord> SlamSystem::local_ba_records() const {
  rust::Vec<LocalBaRecord> out;
  for (const auto& r : impl_->local_ba_records()) {
    LocalBaRecord o;
    o.frame_index = r.frame_index;
    o.window = r.window;
    o.fixed = r.fixed;
    o.points = r.points;
    o.observations = r.observations;
    o.ms = r.ms;
    o.aborted = r.aborted;
    o.discarded = r.discarded;
    out.push_back(o);
  }
  return out;
}

std::unique_ptr<SlamSystem> new_slam_system(const SlamSettings& settings) {
  return guarded("new_slam_system", [&] { return std::make_unique<SlamSystem>(settings); });
}

}  // namespace rdh::ffi
