// FAST corners per grid cell (ORB-SLAM2's scheme): the level image is cut into cells of about
// `cell_size` pixels; each cell keeps its FAST corners (cv::FAST, 9-16, non-maximum suppression)
// at `ini_threshold`, or those at `min_threshold` when it has none. Implemented as one FAST pass
// at `min_threshold` filtered by score per cell (the same corners, far fewer calls). Every
// corner at a forbidden position is dropped, so no candidate's patch touches the mask or the
// image edge, and wholly forbidden cells contribute nothing.
#pragma once

#include <opencv2/core.hpp>

#include <vector>

namespace rdh::orb {

/// Candidate corners of one level, in level pixels. `forbidden` is CV_8UC1 of the image size
/// (non-zero = not allowed).
std::vector<cv::KeyPoint> detect_fast_grid(const cv::Mat& image, const cv::Mat& forbidden,
                                           int cell_size, int ini_threshold, int min_threshold);

}  // namespace rdh::orb
