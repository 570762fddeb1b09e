#include "rdh/orb/descriptor.h"

#include <opencv2/imgproc.hpp>

#include <array>
#include <cmath>
#include <type_traits>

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
  const int step = static_cast<int>(smoothed.step1());
  const auto& pattern = brief_pattern();
  constexpr std::size_t kTests = std::tuple_size_v<std::remove_reference_t<decltype(pattern)>>;
  // First every rotated test point as an offset from the centre pixel, in a branch-free loop
  // the compiler vectorises; then the lookups. Rounding is half away from zero (it commutes
  // with a sign flip, so 90-degree rotations stay exact): truncating v + copysign(0.5, v) is
  // that rounding, std::lround is a library call per point.
  std::array<int, 2 * kTests> offsets;
  for (std::size_t i = 0; i < 2 * kTests; ++i) {
    const auto& t = pattern[i / 2];
    const std::size_t k = 2 * (i % 2);
    const float px = static_cast<float>(t[k]);
    const float py = static_cast<float>(t[k + 1]);
    const float rx = c * px - s * py;
    const float ry = s * px + c * py;
    offsets[i] = static_cast<int>(ry + std::copysign(0.5F, ry)) * step +
                 static_cast<int>(rx + std::copysign(0.5F, rx));
  }
  for (std::size_t b = 0; b < kTests / 8; ++b) {
    unsigned byte = 0;
    for (std::size_t j = 0; j < 8; ++j) {
      const std::size_t i = 8 * b + j;
      const bool less = centre[offsets[2 * i]] < centre[offsets[2 * i + 1]];
      byte |= static_cast<unsigned>(less) << j;
    }
    out[b] = static_cast<std::uint8_t>(byte);
  }
}

}  // namespace rdh::orb
