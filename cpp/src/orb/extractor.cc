#include "rdh/orb/extractor.h"

#include "rdh/orb/descriptor.h"
#include "rdh/orb/fast_grid.h"
#include "rdh/orb/pyramid.h"
#include "rdh/orb/quadtree.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace rdh::orb {
namespace {

void require(bool ok, const std::string& message) {
  if (!ok) throw std::invalid_argument("ORB settings: " + message);
}

// Every level pixel a keypoint reads lies within kPatchBorder + 0.95 of it (rotated, rounded
// pattern point plus the 7x7 blur footprint), so this disc radius keeps patches off the mask.
constexpr int kForbiddenRadius = kPatchBorder + 1;

}  // namespace

void validate(const OrbSettings& s) {
  require(s.n_features >= 1 && s.n_features <= 100000,
          "n_features must be in 1..=100000 (got " + std::to_string(s.n_features) + ")");
  require(std::isfinite(s.scale_factor) && s.scale_factor > 1.0 && s.scale_factor <= 4.0,
          "scale_factor must be in (1, 4] (got " + std::to_string(s.scale_factor) + ")");
  require(s.n_levels >= 1 && s.n_levels <= 32,
          "n_levels must be in 1..=32 (got " + std::to_string(s.n_levels) + ")");
  require(s.ini_fast_threshold >= 1 && s.ini_fast_threshold <= 254,
          "ini_fast_threshold must be in 1..=254 (got " + std::to_string(s.ini_fast_threshold) + ")");
  require(s.min_fast_threshold >= 1 && s.min_fast_threshold <= s.ini_fast_threshold,
          "min_fast_threshold must be in 1..=ini_fast_threshold (got " +
              std::to_string(s.min_fast_threshold) + ")");
  require(s.cell_size >= 8 && s.cell_size <= 1000,
          "cell_size must be in 8..=1000 (got " + std::to_string(s.cell_size) + ")");
}

std::vector<int> level_budgets(const OrbSettings& s) {
  validate(s);
  const double f = 1.0 / s.scale_factor;
  double per = s.n_features * (1.0 - f) / (1.0 - std::pow(f, s.n_levels));
  std::vector<int> budgets(static_cast<std::size_t>(s.n_levels), 0);
  int sum = 0;
  for (int l = 0; l + 1 < s.n_levels; ++l) {
    budgets[static_cast<std::size_t>(l)] = static_cast<int>(std::lround(per));
    sum += budgets[static_cast<std::size_t>(l)];
    per *= f;
  }
  budgets.back() = std::max(s.n_features - sum, 0);
  return budgets;
}

Features extract_orb(const cv::Mat& gray, const cv::Mat& mask, const OrbSettings& settings) {
  validate(settings);
  if (gray.empty() || gray.type() != CV_8UC1) {
    throw std::invalid_argument("ORB extraction needs a non-empty 8-bit grey image");
  }
  const std::vector<cv::Mat> levels =
      build_image_pyramid(gray, settings.scale_factor, settings.n_levels);
  const std::vector<cv::Mat> forbidden = build_forbidden_pyramid(mask, levels, kForbiddenRadius);
  const std::vector<double> scales = level_scales(settings.scale_factor, settings.n_levels);
  const std::vector<int> budgets = level_budgets(settings);

  Features out;
  out.keypoints.reserve(static_cast<std::size_t>(settings.n_features));
  out.descriptors.reserve(kDescriptorBytes * static_cast<std::size_t>(settings.n_features));
  std::size_t carry = 0;
  for (std::size_t l = 0; l < levels.size(); ++l) {
    const std::size_t budget = static_cast<std::size_t>(budgets[l]) + carry;
    std::vector<cv::KeyPoint> candidates =
        detect_fast_grid(levels[l], forbidden[l], settings.cell_size, settings.ini_fast_threshold,
                         settings.min_fast_threshold);
    const cv::Rect area = allowed_bounds(forbidden[l]);
    const std::vector<cv::KeyPoint> picked = distribute_quadtree(
        candidates, cv::Rect2f(area.x, area.y, area.width, area.height), budget);
    carry = budget - picked.size();
    if (picked.empty()) continue;

    const cv::Mat smoothed = smooth_for_descriptor(levels[l]);
    const float scale = static_cast<float>(scales[l]);
    for (const auto& kp : picked) {
      const int x = static_cast<int>(kp.pt.x);
      const int y = static_cast<int>(kp.pt.y);
      Keypoint k;
      k.x = kp.pt.x * scale;
      k.y = kp.pt.y * scale;
      k.level = static_cast<int>(l);
      k.angle = intensity_centroid_angle(levels[l], x, y);
      k.response = kp.response;
      k.size = static_cast<float>(2 * kPatchRadius + 1) * scale;
      const std::size_t offset = out.descriptors.size();
      out.descriptors.resize(offset + kDescriptorBytes);
      steered_brief(smoothed, x, y, k.angle, out.descriptors.data() + offset);
      out.keypoints.push_back(k);
    }
  }
  return out;
}

}  // namespace rdh::orb
