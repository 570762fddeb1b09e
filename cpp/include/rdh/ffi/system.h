// Bridge adapter of the SLAM core (rdh::slam::System) as an opaque type behind a UniquePtr on
// the Rust side. Images cross as slices: grey 8-bit and depth f32 metres, row-major.
#pragma once

#include "rust/cxx.h"

#include <cstdint>
#include <memory>

namespace rdh::slam {
class System;
}

namespace rdh::ffi {

struct SlamSettings;
struct SlamFrameStats;
struct SlamPose;
struct MappingCounters;
struct LocalBaRecord;
struct TrackedKeypoint;
struct SlamMapPoint;
class Vocabulary;

/// The opaque system.
class SlamSystem {
 public:
  explicit SlamSystem(const SlamSettings& settings);
  ~SlamSystem();
  SlamSystem(const SlamSystem&) = delete;
  SlamSystem& operator=(const SlamSystem&) = delete;

  SlamFrameStats track(rust::Slice<const std::uint8_t> gray, rust::Slice<const float> depth,
                       rust::Slice<const std::uint8_t> mask, bool person_in_view, double timestamp);
  void set_vocabulary(const Vocabulary& vocabulary);
  void finish();
  rust::Vec<SlamPose> camera_trajectory() const;
  rust::Vec<SlamPose> keyframe_trajectory() const;
  MappingCounters mapping_counters() const;
  rust::Vec<LocalBaRecord> local_ba_records() const;
  rust::Vec<TrackedKeypoint> last_frame_keypoints() const;
  SlamPose last_frame_pose() const;
  rust::Vec<SlamMapPoint> map_points() const;
  // Map files (system_map_io.cc).
  rust::Vec<std::uint8_t> save_map();
  void load_map(rust::Slice<const std::uint8_t> bytes, rust::Str name, bool keep_mapping);
  /// The core, for the adapters of other modules (rdh/ffi/loop.h).
  rdh::slam::System& core() { return *impl_; }
  const rdh::slam::System& core() const { return *impl_; }

 private:
  std::unique_ptr<rdh::slam::System> impl_;
  int width_ = 0;
  int height_ = 0;
};

/// A new system; throws std::invalid_argument for bad settings.
std::unique_ptr<SlamSystem> new_slam_system(const SlamSettings& settings);

}  // namespace rdh::ffi
