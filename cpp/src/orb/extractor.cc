#include "rdh/orb/extractor.h"

#include "rdh/orb/descriptor.h"
#include "rdh/orb/fast_grid.h"
#include "rdh/orb/pyramid.h"
#include "rdh/orb/quadtree.h"
#include "rdh/slam/thread_cpu.h"

#include <opencv2/core/utility.hpp>

#include <cmath>
#include <mutex>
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
  require(
      s.ini_fast_threshold >= 1 && s.ini_fast_threshold <= 254,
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

Features extract_orb(const cv::Mat& gray, const cv::Mat& mask, const OrbSettings& settings,
                     double* cpu_ms_correction) {
  validate(settings);
  if (gray.empty() || gray.type() != CV_8UC1) {
    throw std::invalid_argument("ORB extraction needs a non-empty 8-bit grey image");
  }
  const std::vector<cv::Mat> levels =
      build_image_pyramid(gray, settings.scale_factor, settings.n_levels);
  const std::vector<cv::Mat> forbidden = build_forbidden_pyramid(mask, levels, kForbiddenRadius);
  const std::vector<double> scales = level_scales(settings.scale_factor, settings.n_levels);
  const std::vector<int> budgets = level_budgets(settings);
  const std::size_t n = levels.size();

  // The levels are independent except for the budget a level passes on to the next: FAST,
  // the blur and a first selection run on the levels in parallel, the budgets are then passed
  // on in level order, then the descriptors run in parallel again. Each level writes only its
  // own slot, so the result is the same as a sequential pass.
  // CPU accounting: the caller times its own thread. A pool thread's share of the work is
  // not in that, and the caller's own time inside a parallel loop includes waiting (the pool
  // spins before it sleeps). So every loop body times itself, and the correction is the
  // bodies' CPU time minus the caller's CPU time across the loops.
  std::mutex cpu_mutex;
  double cpu_correction = 0.0;
  const auto levels_on_pool = [&](const auto& body) {
    const double caller0 = slam::thread_cpu_ms();
    cv::parallel_for_(
        cv::Range(0, static_cast<int>(n)),
        [&](const cv::Range& range) {
          // A thread waiting inside a nested OpenCV loop may run another level's body; only the
          // outermost body on a thread is timed, or that time would count twice.
          static thread_local int depth = 0;
          struct Nested {
            Nested() { ++depth; }
            ~Nested() { --depth; }
          };
          const bool outermost = depth == 0;
          const double cpu0 = outermost ? slam::thread_cpu_ms() : 0.0;
          {
            const Nested nested;
            for (int l = range.start; l < range.end; ++l) body(static_cast<std::size_t>(l));
          }
          if (!outermost) return;
          const double used = slam::thread_cpu_ms() - cpu0;
          const std::lock_guard<std::mutex> lock(cpu_mutex);
          cpu_correction += used;
        },
        static_cast<double>(n));
    cpu_correction -= slam::thread_cpu_ms() - caller0;
  };

  std::vector<std::vector<cv::KeyPoint>> candidates(n);
  std::vector<cv::Mat> smoothed(n);
  std::vector<std::vector<cv::KeyPoint>> picked(n);
  const auto select = [&](std::size_t l, std::size_t budget) {
    const cv::Rect area = allowed_bounds(forbidden[l]);
    picked[l] = distribute_quadtree(candidates[l],
                                    cv::Rect2f(area.x, area.y, area.width, area.height), budget);
  };
  // Each level's selection is first made with its own budget, as if nothing were passed on
  // (the common case); a level that does receive a remainder is selected again below.
  levels_on_pool([&](std::size_t i) {
    candidates[i] = detect_fast_grid(levels[i], forbidden[i], settings.cell_size,
                                     settings.ini_fast_threshold, settings.min_fast_threshold);
    if (!candidates[i].empty()) smoothed[i] = smooth_for_descriptor(levels[i]);
    select(i, static_cast<std::size_t>(budgets[i]));
  });
  std::size_t carry = 0;
  for (std::size_t l = 0; l < n; ++l) {
    const std::size_t budget = static_cast<std::size_t>(budgets[l]) + carry;
    if (carry > 0) select(l, budget);
    carry = budget - picked[l].size();
  }

  std::vector<std::size_t> first(n + 1, 0);
  for (std::size_t l = 0; l < n; ++l) first[l + 1] = first[l] + picked[l].size();
  Features out;
  out.keypoints.resize(first[n]);
  out.descriptors.resize(kDescriptorBytes * first[n]);
  levels_on_pool([&](std::size_t i) {
    const float scale = static_cast<float>(scales[i]);
    for (std::size_t j = 0; j < picked[i].size(); ++j) {
      const cv::KeyPoint& kp = picked[i][j];
      const int x = static_cast<int>(kp.pt.x);
      const int y = static_cast<int>(kp.pt.y);
      Keypoint& k = out.keypoints[first[i] + j];
      k.x = kp.pt.x * scale;
      k.y = kp.pt.y * scale;
      k.level = static_cast<int>(i);
      k.angle = intensity_centroid_angle(levels[i], x, y);
      k.response = kp.response;
      k.size = static_cast<float>(2 * kPatchRadius + 1) * scale;
      steered_brief(smoothed[i], x, y, k.angle,
                    out.descriptors.data() + kDescriptorBytes * (first[i] + j));
    }
  });
  if (cpu_ms_correction != nullptr) *cpu_ms_correction = cpu_correction;
  return out;
}

}  // namespace rdh::orb
