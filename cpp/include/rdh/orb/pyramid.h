// Image and mask pyramids of the ORB extractor.
//
// Level l is the input scaled by 1 / scale^l (cv::resize, bilinear, each level from the one
// before, as ORB-SLAM2 does). The mask pyramid is conservative: "forbidden" marks every level
// position whose patch of the given radius could touch a masked input pixel (from the input's
// distance transform, with a bound for the level pixel's footprint), so a level's forbidden
// zone may be up to about one level pixel wider than the exact one. Masks are CV_8U,
// 255 = masked, 0 = usable.
#pragma once

#include <opencv2/core.hpp>

#include <vector>

namespace rdh::orb {

/// Scale of each level relative to level 0: scale_factor^l.
std::vector<double> level_scales(double scale_factor, int n_levels);

/// The grey pyramid (CV_8U). Throws std::invalid_argument for an empty or non-CV_8UC1 image.
std::vector<cv::Mat> build_image_pyramid(const cv::Mat& gray, double scale_factor, int n_levels);

/// For each pyramid level, the positions whose disc of `patch_radius` level pixels touches a
/// masked pixel (255) or lies partly outside the image. `mask` may be empty (nothing masked);
/// otherwise it must be CV_8UC1 of the level-0 size. `levels` gives the level sizes.
std::vector<cv::Mat> build_forbidden_pyramid(const cv::Mat& mask,
                                             const std::vector<cv::Mat>& levels, int patch_radius);

/// Bounding box of the allowed (zero) positions of a forbidden map; empty when none is allowed.
cv::Rect allowed_bounds(const cv::Mat& forbidden);

}  // namespace rdh::orb
