#include "rdh/mapping/triangulation.h"

#include "rdh/orb/matcher.h"
#include "rdh/tracking/projection_search.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

namespace rdh::mapping {
namespace {

// 95 % chi-square bound for 1 degree of freedom (unit-variance pixel noise at level 0,
// scaled by the level's sigma^2).
constexpr double kChi2Epipolar = 3.84;
// Rays closer than ~1.1 degrees give depth too poorly conditioned to trust without a sensor.
constexpr double kMinParallaxCos = 0.9998;
// A keypoint this near the epipole (level-0 pixels, times its scale) has no usable epipolar line.
constexpr double kEpipoleRadius = 10.0;

bool free_keypoint(const map::Map& map, const map::KeyFrame& kf, std::size_t i) {
  return map.point(kf.points[i]) == nullptr;
}

Eigen::Matrix3d skew(const Eigen::Vector3d& t) {
  Eigen::Matrix3d s;
  s << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  return s;
}

Eigen::Matrix3d intrinsics(const map::FeatureCamera& c) {
  Eigen::Matrix3d k;
  k << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1;
  return k;
}

/// F with x_b^T F x_a = 0 for pixels x_a of `a` and x_b of `b`.
Eigen::Matrix3d fundamental(const map::KeyFrame& a, const map::KeyFrame& b) {
  const map::Isometry b_from_a = b.cam_from_world * a.cam_from_world.inverse();
  const Eigen::Matrix3d ka_inv = intrinsics(a.features.camera).inverse();
  const Eigen::Matrix3d kb_inv = intrinsics(b.features.camera).inverse();
  return kb_inv.transpose() * skew(b_from_a.translation()) * b_from_a.linear() * ka_inv;
}

/// Candidate index lists to compare: per shared vocabulary node, or all free keypoints.
std::vector<std::pair<std::vector<std::size_t>, std::vector<std::size_t>>> candidate_groups(
    const map::Map& map, const map::KeyFrame& a, const map::KeyFrame& b) {
  std::vector<std::pair<std::vector<std::size_t>, std::vector<std::size_t>>> groups;
  const auto free_of = [&](const map::KeyFrame& kf, const std::vector<std::uint32_t>& ids) {
    std::vector<std::size_t> out;
    for (std::uint32_t i : ids) {
      if (i < kf.points.size() && free_keypoint(map, kf, i)) out.push_back(i);
    }
    return out;
  };
  if (!a.bow_features.empty() && !b.bow_features.empty()) {
    auto ia = a.bow_features.begin();
    auto ib = b.bow_features.begin();
    while (ia != a.bow_features.end() && ib != b.bow_features.end()) {
      if (ia->first < ib->first) {
        ++ia;
      } else if (ib->first < ia->first) {
        ++ib;
      } else {
        auto fa = free_of(a, ia->second);
        auto fb = free_of(b, ib->second);
        if (!fa.empty() && !fb.empty()) groups.emplace_back(std::move(fa), std::move(fb));
        ++ia;
        ++ib;
      }
    }
    return groups;
  }
  std::vector<std::size_t> fa;
  std::vector<std::size_t> fb;
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    if (free_keypoint(map, a, i)) fa.push_back(i);
  }
  for (std::size_t i = 0; i < b.points.size(); ++i) {
    if (free_keypoint(map, b, i)) fb.push_back(i);
  }
  if (!fa.empty() && !fb.empty()) groups.emplace_back(std::move(fa), std::move(fb));
  return groups;
}

/// Distances from the two centres consistent with the two keypoints' pyramid levels.
bool scale_consistent(const map::KeyFrame& a, std::size_t i, const map::KeyFrame& b, std::size_t j,
                      const Eigen::Vector3d& x) {
  const double da = (x - a.camera_center()).norm();
  const double db = (x - b.camera_center()).norm();
  if (!(da > 0 && db > 0)) return false;
  const double ratio_distance = db / da;
  const double ratio_octave =
      a.features.scales[static_cast<std::size_t>(a.features.keys[i].level)] /
      b.features.scales[static_cast<std::size_t>(b.features.keys[j].level)];
  const double factor = 1.5 * std::exp(a.features.log_scale);
  return !(ratio_distance * factor < ratio_octave || ratio_distance > ratio_octave * factor);
}

/// Parallax (cosine) a keypoint's depth measurement gives over the virtual stereo baseline;
/// above 1 without depth, so any ray pair beats it.
double depth_parallax_cos(const map::FrameFeatures& f, std::size_t i) {
  const double z = f.depth[i];
  if (!(z > 0)) return 2.0;
  const double baseline = f.camera.bf / f.camera.fx;
  return std::cos(2.0 * std::atan2(0.5 * baseline, z));
}

Eigen::Vector3d bearing_in_world(const map::KeyFrame& kf, std::size_t i) {
  const auto& c = kf.features.camera;
  const auto& k = kf.features.keys[i];
  const Eigen::Vector3d ray((k.x - c.cx) / c.fx, (k.y - c.cy) / c.fy, 1.0);
  return kf.cam_from_world.linear().transpose() * ray;
}

cv::Matx34d projection(const map::Isometry& cam_from_world) {
  cv::Matx34d p;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) p(r, c) = cam_from_world.linear()(r, c);
    p(r, 3) = cam_from_world.translation()(r);
  }
  return p;
}

}  // namespace

std::vector<std::pair<std::size_t, std::size_t>> match_for_triangulation(
    const map::Map& map, const map::KeyFrame& a, const map::KeyFrame& b,
    const TriangulationSettings& settings) {
  const Eigen::Matrix3d f_ba = fundamental(a, b);
  // a's centre seen from b: keypoints of b near it have a degenerate epipolar line.
  const Eigen::Vector3d ca_in_b = b.cam_from_world * a.camera_center();
  const auto& cb = b.features.camera;
  const bool has_epipole = ca_in_b.z() > 0;
  const double ex = cb.fx * ca_in_b.x() / ca_in_b.z() + cb.cx;
  const double ey = cb.fy * ca_in_b.y() / ca_in_b.z() + cb.cy;

  // b keypoint -> (a keypoint, distance): a b keypoint claimed twice goes to the closer.
  std::map<std::size_t, std::pair<std::size_t, int>> claimed;
  for (const auto& [group_a, group_b] : candidate_groups(map, a, b)) {
    for (std::size_t i : group_a) {
      const auto& ka = a.features.keys[i];
      const Eigen::Vector3d line = f_ba * Eigen::Vector3d(ka.x, ka.y, 1.0);
      const double norm2 = line.x() * line.x() + line.y() * line.y();
      if (!(norm2 > 0)) continue;
      const bool a_has_depth = a.features.depth[i] > 0;
      int best = std::numeric_limits<int>::max();
      int second = std::numeric_limits<int>::max();
      std::size_t best_j = 0;
      for (std::size_t j : group_b) {
        const auto& kb = b.features.keys[j];
        const int d = orb::hamming256(a.features.descriptor(i), b.features.descriptor(j));
        if (d > settings.max_distance || d >= second) continue;
        const double scale = b.features.scales[static_cast<std::size_t>(kb.level)];
        if (!a_has_depth && has_epipole) {
          const double dx = kb.x - ex;
          const double dy = kb.y - ey;
          if (dx * dx + dy * dy < kEpipoleRadius * kEpipoleRadius * scale * scale) continue;
        }
        const double on_line = line.x() * kb.x + line.y() * kb.y + line.z();
        if (on_line * on_line / norm2 > kChi2Epipolar * scale * scale) continue;
        if (d < best) {
          second = best;
          best = d;
          best_j = j;
        } else {
          second = d;
        }
      }
      if (best > settings.max_distance) continue;
      if (second != std::numeric_limits<int>::max() &&
          static_cast<float>(best) >= settings.ratio * static_cast<float>(second)) {
        continue;
      }
      auto it = claimed.find(best_j);
      if (it == claimed.end()) {
        claimed.emplace(best_j, std::make_pair(i, best));
      } else if (best < it->second.second) {
        it->second = {i, best};
      }
    }
  }
  std::vector<std::pair<std::size_t, std::size_t>> matches;
  matches.reserve(claimed.size());
  for (const auto& [j, m] : claimed) matches.emplace_back(m.first, j);
  std::sort(matches.begin(), matches.end());
  if (settings.check_orientation && !matches.empty()) {
    std::vector<float> rotations;
    rotations.reserve(matches.size());
    for (const auto& [i, j] : matches) {
      rotations.push_back(
          tracking::rotation_degrees(a.features.keys[i].angle, b.features.keys[j].angle));
    }
    const auto keep = tracking::orientation_consistent(rotations);
    std::vector<std::pair<std::size_t, std::size_t>> kept;
    for (std::size_t k = 0; k < matches.size(); ++k) {
      if (keep[k]) kept.push_back(matches[k]);
    }
    matches = std::move(kept);
  }
  return matches;
}

TriangulationResult triangulate_new_points(map::Map& map, map::Id keyframe,
                                           const TriangulationSettings& settings) {
  TriangulationResult result;
  const map::KeyFrame* kf = map.keyframe(keyframe);
  if (kf == nullptr || kf->bad) return result;
  for (map::Id n : map.best_covisibles(keyframe, settings.neighbours)) {
    triangulate_pair(map, keyframe, n, settings, result);
  }
  return result;
}

void triangulate_pair(map::Map& map, map::Id keyframe, map::Id n,
                      const TriangulationSettings& settings, TriangulationResult& result) {
  const map::KeyFrame* kf = map.keyframe(keyframe);
  const map::KeyFrame* other = map.keyframe(n);
  if (kf == nullptr || kf->bad || other == nullptr || other->bad || n == keyframe) return;
  // Below the virtual stereo baseline the keypoints' own depth is the better measurement.
  const double virtual_baseline = kf->features.camera.bf / kf->features.camera.fx;
  if ((kf->camera_center() - other->camera_center()).norm() < virtual_baseline) return;
  ++result.pairs;
  const auto matches = match_for_triangulation(map, *kf, *other, settings);
  result.matches += static_cast<long>(matches.size());

  // Decide per match how to place the point; the linear ones are solved in one OpenCV call.
  struct Placed {
    std::size_t i;
    std::size_t j;
    Eigen::Vector3d x;
    bool triangulated;
  };
  std::vector<std::pair<std::size_t, std::size_t>> linear;
  std::vector<Placed> placed;
  for (const auto& [i, j] : matches) {
    const Eigen::Vector3d ra = bearing_in_world(*kf, i);
    const Eigen::Vector3d rb = bearing_in_world(*other, j);
    const double rays_cos = ra.dot(rb) / (ra.norm() * rb.norm());
    const double depth_cos_a = depth_parallax_cos(kf->features, i);
    const double depth_cos_b = depth_parallax_cos(other->features, j);
    const bool any_depth = depth_cos_a <= 1.0 || depth_cos_b <= 1.0;
    if (rays_cos > 0 && rays_cos < std::min(depth_cos_a, depth_cos_b) &&
        (any_depth || rays_cos < kMinParallaxCos)) {
      linear.emplace_back(i, j);
    } else if (depth_cos_a <= 1.0 && depth_cos_a <= depth_cos_b) {
      placed.push_back({i, j, kf->unproject_world(i), false});
    } else if (depth_cos_b <= 1.0) {
      placed.push_back({i, j, other->unproject_world(j), false});
    }
  }
  if (!linear.empty()) {
    const auto& ca = kf->features.camera;
    const auto& cb = other->features.camera;
    cv::Mat xa(2, static_cast<int>(linear.size()), CV_64F);
    cv::Mat xb(2, static_cast<int>(linear.size()), CV_64F);
    for (std::size_t k = 0; k < linear.size(); ++k) {
      const int c = static_cast<int>(k);
      const auto& ka = kf->features.keys[linear[k].first];
      const auto& kb = other->features.keys[linear[k].second];
      xa.at<double>(0, c) = (ka.x - ca.cx) / ca.fx;
      xa.at<double>(1, c) = (ka.y - ca.cy) / ca.fy;
      xb.at<double>(0, c) = (kb.x - cb.cx) / cb.fx;
      xb.at<double>(1, c) = (kb.y - cb.cy) / cb.fy;
    }
    cv::Mat homogeneous;
    cv::triangulatePoints(projection(kf->cam_from_world), projection(other->cam_from_world), xa, xb,
                          homogeneous);
    for (std::size_t k = 0; k < linear.size(); ++k) {
      const int c = static_cast<int>(k);
      const double w = homogeneous.at<double>(3, c);
      if (!(std::abs(w) > 0)) continue;
      const Eigen::Vector3d x(homogeneous.at<double>(0, c) / w, homogeneous.at<double>(1, c) / w,
                              homogeneous.at<double>(2, c) / w);
      if (x.allFinite()) placed.push_back({linear[k].first, linear[k].second, x, true});
    }
  }
  std::sort(placed.begin(), placed.end(), [](const Placed& l, const Placed& r) {
    return std::make_pair(l.i, l.j) < std::make_pair(r.i, r.j);
  });

  for (const auto& [i, j, x, was_linear] : placed) {
    kf = map.keyframe(keyframe);
    other = map.keyframe(n);
    if (!free_keypoint(map, *kf, i) || !free_keypoint(map, *other, j)) continue;
    if (!kf->features.reprojects(i, kf->cam_from_world, x) ||
        !other->features.reprojects(j, other->cam_from_world, x)) {
      continue;
    }
    if (!scale_consistent(*kf, i, *other, j, x)) continue;
    const map::Id pid = map.add_point(x, keyframe, i).id;
    map.add_observation(pid, n, j);
    map.update_descriptor(pid);
    map.update_normal_and_depth(pid);
    // A point from a keypoint the thermal camera did not see waits for the geometric check.
    if (kf->features.in_unknown(i) || other->features.in_unknown(j)) {
      map.point(pid)->unverified = true;
    }
    result.created.push_back(pid);
    result.created_by_triangulation.push_back(was_linear);
    if (was_linear) {
      ++result.triangulated;
    } else {
      ++result.from_depth;
    }
  }
}

}  // namespace rdh::mapping
