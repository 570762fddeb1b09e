#include "rdh/orb/pyramid.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace rdh::orb {

std::vector<double> level_scales(double scale_factor, int n_levels) {
  std::vector<double> scales(static_cast<std::size_t>(n_levels), 1.0);
  for (std::size_t l = 1; l < scales.size(); ++l) scales[l] = scales[l - 1] * scale_factor;
  return scales;
}

std::vector<cv::Mat> build_image_pyramid(const cv::Mat& gray, double scale_factor, int n_levels) {
  if (gray.empty() || gray.type() != CV_8UC1) {
    throw std::invalid_argument("ORB pyramid needs a non-empty 8-bit single-channel image");
  }
  const std::vector<double> scales = level_scales(scale_factor, n_levels);
  std::vector<cv::Mat> levels;
  levels.reserve(scales.size());
  levels.push_back(gray);
  for (std::size_t l = 1; l < scales.size(); ++l) {
    const cv::Size size(static_cast<int>(std::lround(gray.cols / scales[l])),
                        static_cast<int>(std::lround(gray.rows / scales[l])));
    if (size.width < 1 || size.height < 1) break;
    cv::Mat level;
    cv::resize(levels.back(), level, size, 0, 0, cv::INTER_LINEAR);
    levels.push_back(level);
  }
  return levels;
}

namespace {

// Positions closer than `radius` (+ the pixel itself) to the image edge, as 255.
void mark_border(cv::Mat& forbidden, int radius) {
  const int w = forbidden.cols;
  const int h = forbidden.rows;
  const int r = std::min(radius, std::max(w, h));
  forbidden(cv::Rect(0, 0, w, std::min(r, h))).setTo(255);
  forbidden(cv::Rect(0, std::max(0, h - r), w, std::min(r, h))).setTo(255);
  forbidden(cv::Rect(0, 0, std::min(r, w), h)).setTo(255);
  forbidden(cv::Rect(std::max(0, w - r), 0, std::min(r, w), h)).setTo(255);
}

// Level pixels whose disc of `radius` level pixels may touch a masked level-0 pixel, from the
// level-0 distance map sampled at the level pixel's centre. A level pixel spans s level-0
// pixels (s = level-0 size / level size); the bound adds the footprint's half diagonal and
// the sampling's rounding, so the result covers every position the patch could reach.
cv::Mat forbidden_at_level(const cv::Mat& distance, cv::Size size, int radius) {
  const double sx = static_cast<double>(distance.cols) / size.width;
  const double sy = static_cast<double>(distance.rows) / size.height;
  const double s = std::max(sx, sy);
  const float limit = static_cast<float>((radius + 0.7072) * s + 0.7072 + 0.5);
  std::vector<int> columns(static_cast<std::size_t>(size.width));
  for (int x = 0; x < size.width; ++x) {
    const long c = std::lround((x + 0.5) * sx - 0.5);
    columns[static_cast<std::size_t>(x)] =
        static_cast<int>(std::clamp(c, 0L, long{distance.cols - 1}));
  }
  cv::Mat out(size, CV_8UC1);
  for (int y = 0; y < size.height; ++y) {
    const long r = std::clamp(std::lround((y + 0.5) * sy - 0.5), 0L, long{distance.rows - 1});
    const float* d = distance.ptr<float>(static_cast<int>(r));
    std::uint8_t* o = out.ptr<std::uint8_t>(y);
    for (int x = 0; x < size.width; ++x) {
      o[x] = d[columns[static_cast<std::size_t>(x)]] <= limit ? 255 : 0;
    }
  }
  return out;
}

}  // namespace

std::vector<cv::Mat> build_forbidden_pyramid(const cv::Mat& mask,
                                             const std::vector<cv::Mat>& levels, int patch_radius) {
  if (levels.empty()) return {};
  const bool has_mask = !mask.empty();
  if (has_mask && (mask.type() != CV_8UC1 || mask.size() != levels[0].size())) {
    throw std::invalid_argument("ORB mask must be 8-bit single-channel of the image size (" +
                                std::to_string(levels[0].cols) + "x" +
                                std::to_string(levels[0].rows) + ")");
  }
  // One exact Euclidean distance transform at level 0 serves every level (one per level cost
  // as much as the rest of the extraction).
  cv::Mat distance;
  if (has_mask && cv::countNonZero(mask) > 0) {
    const cv::Mat free = mask == 0;
    cv::distanceTransform(free, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  }
  std::vector<cv::Mat> forbidden;
  forbidden.reserve(levels.size());
  for (std::size_t l = 0; l < levels.size(); ++l) {
    const cv::Size size = levels[l].size();
    cv::Mat out(size, CV_8UC1, cv::Scalar(0));
    if (!distance.empty() && l == 0) {
      out = distance <= static_cast<float>(patch_radius);
    } else if (!distance.empty()) {
      out = forbidden_at_level(distance, size, patch_radius);
    }
    mark_border(out, patch_radius);
    forbidden.push_back(out);
  }
  return forbidden;
}

cv::Rect allowed_bounds(const cv::Mat& forbidden) {
  const cv::Mat allowed = forbidden == 0;
  return cv::boundingRect(allowed);
}

}  // namespace rdh::orb
