// Bridge adapter of the frame-to-frame RGB-D odometry (rdh::tracking::RgbdOdometry) as an
// opaque type behind a UniquePtr on the Rust side. Images cross as slices: grey 8-bit and depth
// f32 metres, row-major, same size.
#pragma once

#include "rust/cxx.h"

#include <cstddef>
#include <cstdint>
#include <memory>

namespace rdh::tracking {
class RgbdOdometry;
}

namespace rdh::ffi {

struct PinholeParams;
struct OrbSettings;
struct OdometrySettings;
struct OdometryStep;

/// The opaque odometry.
class RgbdOdometry {
 public:
  RgbdOdometry(const PinholeParams& camera, const OrbSettings& orb,
               const OdometrySettings& settings);
  ~RgbdOdometry();
  RgbdOdometry(const RgbdOdometry&) = delete;
  RgbdOdometry& operator=(const RgbdOdometry&) = delete;

  OdometryStep track(rust::Slice<const std::uint8_t> gray, rust::Slice<const float> depth,
                     std::size_t width, std::size_t height, rust::Slice<const std::uint8_t> mask);

 private:
  std::unique_ptr<rdh::tracking::RgbdOdometry> impl_;
};

/// A new odometry; throws std::invalid_argument for bad settings.
std::unique_ptr<RgbdOdometry> new_rgbd_odometry(const PinholeParams& camera, const OrbSettings& orb,
                                                const OdometrySettings& settings);

}  // namespace rdh::ffi
