#include "rdh/orb/pyramid.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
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

}  // namespace

std::vector<cv::Mat> build_forbidden_pyramid(const cv::Mat& mask, const std::vector<cv::Mat>& levels,
                                             int patch_radius) {
  if (levels.empty()) return {};
  const bool has_mask = !mask.empty();
  if (has_mask && (mask.type() != CV_8UC1 || mask.size() != levels[0].size())) {
    throw std::invalid_argument("ORB mask must be 8-bit single-channel of the image size (" +
                                std::to_string(levels[0].cols) + "x" +
                                std::to_string(levels[0].rows) + ")");
  }
  std::vector<cv::Mat> forbidden;
  forbidden.reserve(levels.size());
  // Float area resampling, so that a masked pixel covering a sliver of a level pixel still
  // leaves a value > 0 there (8-bit rounding would drop it).
  cv::Mat masked_f;
  if (has_mask) {
    cv::Mat binary = mask > 0;
    binary.convertTo(masked_f, CV_32F);
  }
  for (std::size_t l = 0; l < levels.size(); ++l) {
    const cv::Size size = levels[l].size();
    cv::Mat out(size, CV_8UC1, cv::Scalar(0));
    if (has_mask) {
      if (l > 0) {
        cv::Mat down;
        cv::resize(masked_f, down, size, 0, 0, cv::INTER_AREA);
        masked_f = down;
      }
      cv::Mat level_mask = masked_f > 0.0F;
      if (cv::countNonZero(level_mask) > 0) {
        // Distance from each pixel to the nearest masked pixel (exact Euclidean).
        cv::Mat free = level_mask == 0;
        cv::Mat distance;
        cv::distanceTransform(free, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
        out = distance <= static_cast<float>(patch_radius);
      }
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
