#include "rdh/orb/descriptor.h"

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstring>

namespace rdh::orb {

cv::Mat smooth_for_descriptor(const cv::Mat& image) {
  cv::Mat out;
  cv::GaussianBlur(image, out, cv::Size(2 * kBlurRadius + 1, 2 * kBlurRadius + 1), 2.0, 2.0,
                   cv::BORDER_REFLECT_101);
  return out;
}

void steered_brief(const cv::Mat& smoothed, int x, int y, float angle, std::uint8_t* out) {
  const float c = std::cos(angle);
  const float s = std::sin(angle);
  const std::uint8_t* centre = smoothed.ptr<std::uint8_t>(y) + x;
  const long step = static_cast<long>(smoothed.step1());
  // Rotate and round each test point half away from zero (rounding commutes with a sign flip,
  // so 90-degree rotations stay exact), as an offset from the centre pixel. Inline rounding:
  // std::lround is a library call, and 512 of them dominate the descriptor's cost.
  const auto round = [](float v) { return static_cast<long>(v + (v >= 0.0F ? 0.5F : -0.5F)); };
  const auto offset = [&](int px, int py) {
    const long rx = round(c * static_cast<float>(px) - s * static_cast<float>(py));
    const long ry = round(s * static_cast<float>(px) + c * static_cast<float>(py));
    return ry * step + rx;
  };
  std::memset(out, 0, 32);
  const auto& pattern = brief_pattern();
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    const auto& t = pattern[i];
    if (centre[offset(t[0], t[1])] < centre[offset(t[2], t[3])]) {
      out[i / 8] = static_cast<std::uint8_t>(out[i / 8] | (1U << (i % 8)));
    }
  }
}

}  // namespace rdh::orb
