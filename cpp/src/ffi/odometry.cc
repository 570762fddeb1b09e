#include "rdh/ffi/odometry.h"

#include "convert.h"
#include "rdh/ffi/guard.h"
#include "rdh/tracking/rgbd_odometry.h"
#include "rdhslam/src/ffi.rs.h"

#include <limits>
#include <stdexcept>
#include <string>

namespace rdh::ffi {
namespace {

rdh::tracking::OdometrySettings to_settings(const OdometrySettings& s) {
  rdh::tracking::OdometrySettings out;
  out.bf = s.bf;
  out.min_depth = s.min_depth;
  out.max_depth = s.max_depth;
  out.match_ratio = s.match_ratio;
  out.match_max_distance = s.match_max_distance;
  out.pnp_reprojection_px = s.pnp_reprojection_px;
  out.pnp_iterations = s.pnp_iterations;
  out.pnp_confidence = s.pnp_confidence;
  out.min_inliers = s.min_inliers;
  return out;
}

void check_size(std::size_t got, std::size_t width, std::size_t height, const char* what) {
  if (width == 0 || height == 0 ||
      width > static_cast<std::size_t>(std::numeric_limits<int>::max()) ||
      height > static_cast<std::size_t>(std::numeric_limits<int>::max()) ||
      width > std::numeric_limits<std::size_t>::max() / height) {
    throw std::invalid_argument("bad image size " + std::to_string(width) + "x" +
                                std::to_string(height));
  }
  if (got != width * height) {
    throw std::invalid_argument(std::string(what) + " buffer holds " + std::to_string(got) +
                                " values, a " + std::to_string(width) + "x" +
                                std::to_string(height) + " image needs " +
                                std::to_string(width * height));
  }
}

}  // namespace

RgbdOdometry::RgbdOdometry(const PinholeParams& camera, const OrbSettings& orb,
                           const OdometrySettings& settings)
    : impl_(std::make_unique<rdh::tracking::RgbdOdometry>(to_pinhole(camera), to_orb_settings(orb),
                                                          to_settings(settings))) {}

RgbdOdometry::~RgbdOdometry() = default;

OdometryStep RgbdOdometry::track(rust::Slice<const std::uint8_t> gray,
                                 rust::Slice<const float> depth, std::size_t width,
                                 std::size_t height, rust::Slice<const std::uint8_t> mask) {
  return guarded("RgbdOdometry::track", [&] {
    check_size(gray.size(), width, height, "grey image");
    check_size(depth.size(), width, height, "depth");
    if (!mask.empty()) check_size(mask.size(), width, height, "mask");
    const int w = static_cast<int>(width);
    const int h = static_cast<int>(height);
    // Header-only wraps; the odometry never writes through them.
    const cv::Mat g(h, w, CV_8UC1, const_cast<std::uint8_t*>(gray.data()));
    const cv::Mat d(h, w, CV_32FC1, const_cast<float*>(depth.data()));
    const cv::Mat m =
        mask.empty() ? cv::Mat() : cv::Mat(h, w, CV_8UC1, const_cast<std::uint8_t*>(mask.data()));
    const auto s = impl_->track(g, d, m);
    OdometryStep out;
    out.cam_from_world = from_pose(s.cam_from_world);
    out.tracked = s.tracked;
    out.initialised = s.initialised;
    out.n_features = s.n_features;
    out.n_with_depth = s.n_with_depth;
    out.n_matches = s.n_matches;
    out.n_pnp_inliers = s.n_pnp_inliers;
    out.n_inliers = s.n_inliers;
    return out;
  });
}

std::unique_ptr<RgbdOdometry> new_rgbd_odometry(const PinholeParams& camera, const OrbSettings& orb,
                                                const OdometrySettings& settings) {
  return guarded("new_rgbd_odometry",
                 [&] { return std::make_unique<RgbdOdometry>(camera, orb, settings); });
}

}  // namespace rdh::ffi
