#include "rdh/tracking/frame.h"

namespace rdh::tracking {

int Frame::matched_inliers() const {
  int n = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (points[i] != map::kNone && !outlier[i]) ++n;
  }
  return n;
}

void Frame::clear_matches() {
  points.assign(features.size(), map::kNone);
  outlier.assign(features.size(), false);
}

}  // namespace rdh::tracking
