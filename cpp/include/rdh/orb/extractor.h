// The ORB extractor of the tracker (paper §2.2; ORB-SLAM2's design, our code), with a static mask.
//
// Per pyramid level (8 levels of scale 1.2 by default) the keypoint budget is ORB-SLAM2's
// geometric split of `n_features` (level l gets a share proportional to scale^-l); FAST corners
// are found per ~30-px cell (threshold 20, then 7), spread by quadtree selection, oriented by
// intensity centroid and described by steered BRIEF. Masked pixels (255, e.g. people seen by the
// thermal camera) are honoured at every level with a conservatively downscaled and dilated mask:
// no keypoint's orientation or descriptor patch (including the blur footprint) touches a masked
// pixel or the image edge. Candidates in masked areas never enter the selection, so the level's
// budget goes to the unmasked cells; a level that cannot fill its budget passes the remainder
// to the next level. The result is deterministic and does not depend on the thread count.
//
// Errors: std::invalid_argument for bad settings or images.
#pragma once

#include "rdh/orb/types.h"

#include <opencv2/core.hpp>

namespace rdh::orb {

/// Check the settings; throws std::invalid_argument naming the first bad field.
void validate(const OrbSettings& settings);

/// Extract ORB features from a CV_8UC1 image; `mask` is empty or CV_8UC1 of the same size
/// (non-zero = masked). The levels are processed on OpenCV's thread pool; when
/// `cpu_ms_correction` is given it receives what to add to the caller's thread CPU time over
/// the call to get the extraction's CPU cost: the pool threads' work, minus the caller's
/// waiting for them.
Features extract_orb(const cv::Mat& gray, const cv::Mat& mask, const OrbSettings& settings,
                     double* cpu_ms_correction = nullptr);

/// ORB-SLAM2's per-level budget: n_features * (1 - 1/s) / (1 - (1/s)^n) * (1/s)^l, rounded,
/// the last level taking the remainder.
std::vector<int> level_budgets(const OrbSettings& settings);

}  // namespace rdh::orb
