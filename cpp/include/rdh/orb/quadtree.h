// Uniform spatial selection of keypoints by quadtree subdivision (ORB-SLAM2's idea, our code).
//
// The bounding region is split into roughly square root nodes; nodes holding more than one
// candidate are split into four, breadth first, until there are at least `budget` non-empty
// nodes or no node can be split (when a full round would overshoot, the most populated nodes are
// split first). Each node then keeps its strongest candidate; if that gives more than `budget`,
// the weakest are dropped. Ties are broken by position, so the result is deterministic.
#pragma once

#include <opencv2/core.hpp>

#include <cstddef>
#include <vector>

namespace rdh::orb {

/// At most `budget` keypoints of `candidates`, spread over `region` (level pixels).
std::vector<cv::KeyPoint> distribute_quadtree(const std::vector<cv::KeyPoint>& candidates,
                                              const cv::Rect2f& region, std::size_t budget);

}  // namespace rdh::orb
