#include "rdh/orb/fast_grid.h"

#include "rdh/orb/pyramid.h"

#include <opencv2/features2d.hpp>

#include <algorithm>
#include <cmath>

namespace rdh::orb {
namespace {

// FAST needs 3 pixels around a corner for its Bresenham circle.
constexpr int kFastRadius = 3;

}  // namespace

std::vector<cv::KeyPoint> detect_fast_grid(const cv::Mat& image, const cv::Mat& forbidden,
                                           int cell_size, int ini_threshold, int min_threshold) {
  std::vector<cv::KeyPoint> out;
  const cv::Rect area = allowed_bounds(forbidden);
  if (area.width <= 0 || area.height <= 0) return out;
  const int n_cols = std::max(1, static_cast<int>(std::lround(area.width / double(cell_size))));
  const int n_rows = std::max(1, static_cast<int>(std::lround(area.height / double(cell_size))));
  const int cell_w = (area.width + n_cols - 1) / n_cols;
  const int cell_h = (area.height + n_rows - 1) / n_rows;

  // One FAST pass at the low threshold over the allowed area plus FAST's margin. A FAST score
  // does not depend on the detection threshold, and a corner scoring >= ini_threshold can only
  // be suppressed by a neighbour scoring higher (so also >= ini_threshold): filtering this
  // pass by score gives exactly the corners a pass at ini_threshold would find.
  const cv::Rect roi = cv::Rect(area.x - kFastRadius, area.y - kFastRadius,
                                area.width + 2 * kFastRadius, area.height + 2 * kFastRadius) &
                       cv::Rect(0, 0, image.cols, image.rows);
  std::vector<cv::KeyPoint> corners;
  cv::FAST(image(roi), corners, min_threshold, true);

  // Bucket the allowed corners by cell.
  std::vector<std::vector<cv::KeyPoint>> cells(static_cast<std::size_t>(n_cols * n_rows));
  for (auto kp : corners) {
    const int x = static_cast<int>(kp.pt.x) + roi.x;
    const int y = static_cast<int>(kp.pt.y) + roi.y;
    if (!area.contains(cv::Point(x, y)) || forbidden.at<std::uint8_t>(y, x) != 0) continue;
    const int c = std::min((x - area.x) / cell_w, n_cols - 1);
    const int r = std::min((y - area.y) / cell_h, n_rows - 1);
    kp.pt = cv::Point2f(static_cast<float>(x), static_cast<float>(y));
    cells[static_cast<std::size_t>(r * n_cols + c)].push_back(kp);
  }
  // Per cell: the corners passing ini_threshold, or all of them when none does.
  const float strong = static_cast<float>(ini_threshold);
  for (const auto& cell : cells) {
    const bool any_strong = std::any_of(
        cell.begin(), cell.end(), [&](const cv::KeyPoint& k) { return k.response >= strong; });
    for (const auto& kp : cell) {
      if (!any_strong || kp.response >= strong) out.push_back(kp);
    }
  }
  return out;
}

}  // namespace rdh::orb
