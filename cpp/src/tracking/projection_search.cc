#include "rdh/tracking/projection_search.h"

#include "rdh/orb/matcher.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace rdh::tracking {
namespace {

constexpr int kRotationBins = 30;

struct Projection {
  double u = 0.0;
  double v = 0.0;
  double u_right = 0.0;
  double z = 0.0;
};

bool project(const map::FrameFeatures& f, const map::Isometry& cam_from_world,
             const Eigen::Vector3d& p_w, Projection& out) {
  const Eigen::Vector3d p_c = cam_from_world * p_w;
  if (!(p_c.z() > 1e-6)) return false;
  out.z = p_c.z();
  out.u = f.camera.fx * p_c.x() / p_c.z() + f.camera.cx;
  out.v = f.camera.fy * p_c.y() / p_c.z() + f.camera.cy;
  out.u_right = out.u - f.camera.bf / p_c.z();
  return f.in_image(out.u, out.v);
}

// Whether a keypoint is free to take a new match in the frame.
bool free_keypoint(const Frame& frame, std::size_t i, const map::Map& map) {
  const map::Id p = frame.points[i];
  return p == map::kNone || map.point(p) == nullptr;
}

}  // namespace

float rotation_degrees(float from, float to) {
  float d = (from - to) * static_cast<float>(180.0 / M_PI);
  while (d < 0) d += 360.0F;
  while (d >= 360.0F) d -= 360.0F;
  return d;
}

std::vector<bool> orientation_consistent(const std::vector<float>& rotations) {
  std::array<int, kRotationBins> counts{};
  std::vector<int> bin(rotations.size());
  for (std::size_t i = 0; i < rotations.size(); ++i) {
    bin[i] = static_cast<int>(std::lround(rotations[i] * kRotationBins / 360.0F)) % kRotationBins;
    ++counts[static_cast<std::size_t>(bin[i])];
  }
  std::array<int, kRotationBins> order{};
  for (int b = 0; b < kRotationBins; ++b) order[static_cast<std::size_t>(b)] = b;
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return counts[static_cast<std::size_t>(a)] > counts[static_cast<std::size_t>(b)];
  });
  const int top = counts[static_cast<std::size_t>(order[0])];
  std::array<bool, kRotationBins> keep{};
  keep[static_cast<std::size_t>(order[0])] = true;
  // A secondary bin counts only when it is not noise next to the dominant one.
  for (int k = 1; k < 3; ++k) {
    const int c = counts[static_cast<std::size_t>(order[static_cast<std::size_t>(k)])];
    if (c > 0 && c >= 0.1 * top)
      keep[static_cast<std::size_t>(order[static_cast<std::size_t>(k)])] = true;
  }
  std::vector<bool> out(rotations.size());
  for (std::size_t i = 0; i < rotations.size(); ++i)
    out[i] = keep[static_cast<std::size_t>(bin[i])];
  return out;
}

int match_last_frame(Frame& current, const Frame& last, const map::Map& map, double radius_px,
                     bool check_orientation) {
  const auto& f = current.features;
  const int n_levels = static_cast<int>(f.scales.size());
  std::vector<std::size_t> matched;
  std::vector<float> rotations;
  for (std::size_t i = 0; i < last.points.size(); ++i) {
    if (last.points[i] == map::kNone || last.outlier[i]) continue;
    const map::MapPoint* mp = map.point(last.points[i]);
    if (mp == nullptr) continue;
    Projection pr;
    if (!project(f, current.cam_from_world, mp->position, pr)) continue;
    const int level = last.features.keys[i].level;
    const double r = radius_px * f.scales[static_cast<std::size_t>(level)];
    const auto candidates =
        f.in_area(pr.u, pr.v, r, std::max(0, level - 1), std::min(n_levels - 1, level + 1));
    int best = std::numeric_limits<int>::max();
    std::size_t best_index = 0;
    for (std::size_t c : candidates) {
      if (!free_keypoint(current, c, map)) continue;
      if (f.u_right[c] >= 0 && std::abs(pr.u_right - f.u_right[c]) > r) continue;
      const int d = orb::hamming256(mp->descriptor.data(), f.descriptor(c));
      if (d < best) {
        best = d;
        best_index = c;
      }
    }
    if (best <= kMatchHigh) {
      current.points[best_index] = last.points[i];
      current.outlier[best_index] = false;
      matched.push_back(best_index);
      rotations.push_back(rotation_degrees(last.features.keys[i].angle, f.keys[best_index].angle));
    }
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

int match_local_points(Frame& current, const std::vector<map::Id>& points, map::Map& map,
                       double radius_px, float ratio) {
  const auto& f = current.features;
  const int n_levels = static_cast<int>(f.scales.size());
  const Eigen::Vector3d center = current.cam_from_world.inverse().translation();
  int n = 0;
  for (map::Id pid : points) {
    map::MapPoint* mp = map.point(pid);
    if (mp == nullptr || mp->last_frame_seen == current.index) continue;
    Projection pr;
    if (!project(f, current.cam_from_world, mp->position, pr)) continue;
    const Eigen::Vector3d po = mp->position - center;
    const double distance = po.norm();
    if (distance < 0.8 * mp->min_distance || distance > 1.2 * mp->max_distance) continue;
    const double view_cos = po.dot(mp->normal) / distance;
    if (view_cos < 0.5) continue;
    const int level = mp->predict_level(distance, n_levels, f.log_scale);
    ++mp->visible;
    const double r =
        (view_cos > 0.998 ? 2.5 : 4.0) * radius_px * f.scales[static_cast<std::size_t>(level)];
    const auto candidates = f.in_area(pr.u, pr.v, r, std::max(0, level - 1), level);
    int best = std::numeric_limits<int>::max();
    int second = std::numeric_limits<int>::max();
    int best_level = -1;
    int second_level = -1;
    std::size_t best_index = 0;
    for (std::size_t c : candidates) {
      if (!free_keypoint(current, c, map)) continue;
      if (f.u_right[c] >= 0 && std::abs(pr.u_right - f.u_right[c]) > r) continue;
      const int d = orb::hamming256(mp->descriptor.data(), f.descriptor(c));
      if (d < best) {
        second = best;
        second_level = best_level;
        best = d;
        best_level = f.keys[c].level;
        best_index = c;
      } else if (d < second) {
        second = d;
        second_level = f.keys[c].level;
      }
    }
    if (best > kMatchHigh) continue;
    if (best_level == second_level && best > ratio * second) continue;
    current.points[best_index] = pid;
    current.outlier[best_index] = false;
    ++n;
  }
  return n;
}

int match_keyframe_brute_force(Frame& current, const map::KeyFrame& keyframe, float ratio,
                               bool min_distance_rejection, bool check_orientation) {
  std::vector<std::size_t> kf_index;
  std::vector<std::uint8_t> query;
  for (std::size_t i = 0; i < keyframe.points.size(); ++i) {
    if (keyframe.points[i] == map::kNone) continue;
    kf_index.push_back(i);
    const auto* d = keyframe.features.descriptor(i);
    query.insert(query.end(), d, d + orb::kDescriptorBytes);
  }
  if (kf_index.empty() || current.features.size() == 0) return 0;
  orb::MatchOptions options;
  options.max_distance = kMatchLow + kMatchLow / 4;
  options.ratio = ratio;
  options.min_distance_rejection = min_distance_rejection;
  const auto matches = orb::match_brute_force(query, current.features.descriptors, options);
  std::vector<std::size_t> matched;
  std::vector<float> rotations;
  for (const auto& m : matches) {
    if (current.points[m.train] != map::kNone) continue;
    current.points[m.train] = keyframe.points[kf_index[m.query]];
    current.outlier[m.train] = false;
    matched.push_back(m.train);
    rotations.push_back(rotation_degrees(keyframe.features.keys[kf_index[m.query]].angle,
                                         current.features.keys[m.train].angle));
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

int fuse_points(map::Map& map, map::Id keyframe, const std::vector<map::Id>& points,
                double radius_px) {
  int fused = 0;
  for (map::Id pid : points) {
    const map::KeyFrame* kf = map.keyframe(keyframe);
    const map::MapPoint* mp = map.point(pid);
    if (kf == nullptr || kf->bad || mp == nullptr || mp->observations.count(keyframe) != 0)
      continue;
    const auto& f = kf->features;
    Projection pr;
    if (!project(f, kf->cam_from_world, mp->position, pr)) continue;
    const Eigen::Vector3d po = mp->position - kf->camera_center();
    const double distance = po.norm();
    if (distance < 0.8 * mp->min_distance || distance > 1.2 * mp->max_distance) continue;
    if (po.dot(mp->normal) < 0.5 * distance) continue;
    const int n_levels = static_cast<int>(f.scales.size());
    const int level = mp->predict_level(distance, n_levels, f.log_scale);
    const double r = radius_px * f.scales[static_cast<std::size_t>(level)];
    int best = std::numeric_limits<int>::max();
    std::size_t best_index = 0;
    for (std::size_t c : f.in_area(pr.u, pr.v, r, std::max(0, level - 1), level)) {
      const double eu = pr.u - f.keys[c].x;
      const double ev = pr.v - f.keys[c].y;
      const double inv_s2 = f.inv_sigma2[static_cast<std::size_t>(f.keys[c].level)];
      if (f.u_right[c] >= 0) {
        const double er = pr.u_right - f.u_right[c];
        if ((eu * eu + ev * ev + er * er) * inv_s2 > 7.8) continue;
      } else if ((eu * eu + ev * ev) * inv_s2 > 5.99) {
        continue;
      }
      const int d = orb::hamming256(mp->descriptor.data(), f.descriptor(c));
      if (d < best) {
        best = d;
        best_index = c;
      }
    }
    if (best > kMatchLow) continue;
    const map::Id existing = kf->points[best_index];
    if (existing != map::kNone && map.point(existing) != nullptr) {
      if (existing == pid) continue;
      const std::size_t n_existing = map.point(existing)->observations.size();
      if (n_existing > mp->observations.size()) {
        map.replace_point(pid, existing);
      } else {
        map.replace_point(existing, pid);
      }
    } else {
      map.add_observation(pid, keyframe, best_index);
    }
    ++fused;
  }
  return fused;
}

}  // namespace rdh::tracking
