#include "rdh/tracking/bow_matching.h"

#include "rdh/orb/matcher.h"
#include "rdh/tracking/projection_search.h"

#include <cmath>
#include <limits>

namespace rdh::tracking {

int match_by_bow(Frame& current, const place::FeatureVector& frame_features,
                 const map::KeyFrame& keyframe, const map::Map& map, float ratio,
                 bool check_orientation) {
  const auto& f = current.features;
  std::vector<std::size_t> matched;
  std::vector<float> rotations;
  auto it_kf = keyframe.bow_features.begin();
  auto it_f = frame_features.begin();
  // Both indices are ordered by node: walk them together and compare within common nodes.
  while (it_kf != keyframe.bow_features.end() && it_f != frame_features.end()) {
    if (it_kf->first < it_f->first) {
      ++it_kf;
      continue;
    }
    if (it_f->first < it_kf->first) {
      ++it_f;
      continue;
    }
    for (std::uint32_t ik : it_kf->second) {
      if (ik >= keyframe.points.size()) continue;
      const map::MapPoint* mp = map.point(keyframe.points[ik]);
      if (mp == nullptr) continue;
      const std::uint8_t* d_kf = keyframe.features.descriptor(ik);
      int best = std::numeric_limits<int>::max();
      int second = std::numeric_limits<int>::max();
      std::size_t best_index = 0;
      for (std::uint32_t jf : it_f->second) {
        if (jf >= current.points.size()) continue;
        if (current.points[jf] != map::kNone && map.point(current.points[jf]) != nullptr) continue;
        const int d = orb::hamming256(d_kf, f.descriptor(jf));
        if (d < best) {
          second = best;
          best = d;
          best_index = jf;
        } else if (d < second) {
          second = d;
        }
      }
      if (best > kMatchLow || static_cast<float>(best) >= ratio * static_cast<float>(second)) {
        continue;
      }
      current.points[best_index] = keyframe.points[ik];
      current.outlier[best_index] = false;
      matched.push_back(best_index);
      rotations.push_back(
          rotation_degrees(keyframe.features.keys[ik].angle, f.keys[best_index].angle));
    }
    ++it_kf;
    ++it_f;
  }
  int n = static_cast<int>(matched.size());
  if (check_orientation && !matched.empty()) {
    const auto keep = orientation_consistent(rotations);
    for (std::size_t k = 0; k < matched.size(); ++k) {
      if (!keep[k]) {
        current.points[matched[k]] = map::kNone;
        --n;
      }
    }
  }
  return n;
}

}  // namespace rdh::tracking
