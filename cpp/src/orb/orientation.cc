#include "rdh/orb/descriptor.h"

#include <array>
#include <cmath>

namespace rdh::orb {
namespace {

// Half-width of the disc row at each |dy|: floor(sqrt(r^2 - dy^2)). The integer disc is
// symmetric under 90-degree rotations, so orientations rotate exactly with the image.
const std::array<int, kPatchRadius + 1>& disc_half_widths() {
  static const std::array<int, kPatchRadius + 1> widths = [] {
    std::array<int, kPatchRadius + 1> w{};
    for (int dy = 0; dy <= kPatchRadius; ++dy) {
      int dx = 0;
      while ((dx + 1) * (dx + 1) + dy * dy <= kPatchRadius * kPatchRadius) ++dx;
      w[static_cast<std::size_t>(dy)] = dx;
    }
    return w;
  }();
  return widths;
}

constexpr float kTwoPi = 6.283185307179586F;

}  // namespace

float intensity_centroid_angle(const cv::Mat& image, int x, int y) {
  const auto& half = disc_half_widths();
  long m10 = 0;
  long m01 = 0;
  for (int dy = -kPatchRadius; dy <= kPatchRadius; ++dy) {
    const std::uint8_t* row = image.ptr<std::uint8_t>(y + dy);
    const int hw = half[static_cast<std::size_t>(std::abs(dy))];
    long row_sum = 0;
    for (int dx = -hw; dx <= hw; ++dx) {
      const long v = row[x + dx];
      m10 += dx * v;
      row_sum += v;
    }
    m01 += dy * row_sum;
  }
  if (m10 == 0 && m01 == 0) return 0.0F;
  float angle = std::atan2(static_cast<float>(m01), static_cast<float>(m10));
  if (angle < 0.0F) angle += kTwoPi;
  if (angle >= kTwoPi) angle -= kTwoPi;
  return angle;
}

}  // namespace rdh::orb
