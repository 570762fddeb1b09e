#include "rdh/map/features.h"

#include <algorithm>
#include <cmath>

namespace rdh::map {
namespace {

// A cell index, -1 or `cells` outside the grid. Clamped before the conversion: a position far
// outside the image (a loaded map's keypoint, a wide search radius) must not overflow int.
int cell_of(double v, int size, int cells) {
  const double c = std::floor(v * cells / std::max(size, 1));
  if (!(c >= 0.0)) return -1;
  return c >= cells ? cells : static_cast<int>(c);
}
int cell_col(double x, int width) { return cell_of(x, width, kGridCols); }
int cell_row(double y, int height) { return cell_of(y, height, kGridRows); }

}  // namespace

Eigen::Vector3d FrameFeatures::unproject(std::size_t i) const {
  const double z = depth[i];
  return {(keys[i].x - camera.cx) * z / camera.fx, (keys[i].y - camera.cy) * z / camera.fy, z};
}

bool FrameFeatures::reprojects(std::size_t i, const Eigen::Isometry3d& cam_from_world,
                               const Eigen::Vector3d& x) const {
  constexpr double kChi2Mono = 5.991;
  constexpr double kChi2Stereo = 7.815;
  const Eigen::Vector3d p = cam_from_world * x;
  if (!(p.z() > 0)) return false;
  const double u = camera.fx * p.x() / p.z() + camera.cx;
  const double v = camera.fy * p.y() / p.z() + camera.cy;
  const auto& k = keys[i];
  double e2 = (u - k.x) * (u - k.x) + (v - k.y) * (v - k.y);
  const double inv_s2 = inv_sigma2[static_cast<std::size_t>(k.level)];
  if (u_right[i] >= 0) {
    const double ur = u - camera.bf / p.z();
    e2 += (ur - u_right[i]) * (ur - u_right[i]);
    return e2 * inv_s2 <= kChi2Stereo;
  }
  return e2 * inv_s2 <= kChi2Mono;
}

std::vector<std::size_t> FrameFeatures::in_area(double x, double y, double r, int min_level,
                                                int max_level) const {
  std::vector<std::size_t> out;
  const int c0 = std::max(0, cell_col(x - r, camera.width));
  const int c1 = std::min(kGridCols - 1, cell_col(x + r, camera.width));
  const int r0 = std::max(0, cell_row(y - r, camera.height));
  const int r1 = std::min(kGridRows - 1, cell_row(y + r, camera.height));
  if (c0 > c1 || r0 > r1) return out;
  for (int row = r0; row <= r1; ++row) {
    for (int col = c0; col <= c1; ++col) {
      for (std::size_t i : grid[static_cast<std::size_t>(row * kGridCols + col)]) {
        const auto& k = keys[i];
        if (k.level < min_level || (max_level >= 0 && k.level > max_level)) continue;
        const double dx = k.x - x;
        const double dy = k.y - y;
        if (std::abs(dx) < r && std::abs(dy) < r) out.push_back(i);
      }
    }
  }
  return out;
}

FrameFeatures make_features(orb::Features&& extracted, const std::vector<float>& depth_at_keys,
                            const FeatureCamera& camera, const orb::OrbSettings& orb) {
  FrameFeatures f;
  f.camera = camera;
  f.keys = std::move(extracted.keypoints);
  f.descriptors = std::move(extracted.descriptors);
  const std::size_t n = f.keys.size();
  f.depth.assign(n, 0.0);
  f.u_right.assign(n, -1.0);
  for (std::size_t i = 0; i < n && i < depth_at_keys.size(); ++i) {
    const double z = depth_at_keys[i];
    if (std::isfinite(z) && z >= camera.min_depth && z <= camera.max_depth) {
      f.depth[i] = z;
      f.u_right[i] = f.keys[i].x - camera.bf / z;
    }
  }
  f.scales.resize(static_cast<std::size_t>(orb.n_levels));
  f.inv_sigma2.resize(f.scales.size());
  double s = 1.0;
  for (std::size_t l = 0; l < f.scales.size(); ++l) {
    f.scales[l] = s;
    f.inv_sigma2[l] = 1.0 / (s * s);
    s *= orb.scale_factor;
  }
  f.log_scale = std::log(orb.scale_factor);
  f.grid.assign(static_cast<std::size_t>(kGridCols * kGridRows), {});
  for (std::size_t i = 0; i < n; ++i) {
    const int col = cell_col(f.keys[i].x, camera.width);
    const int row = cell_row(f.keys[i].y, camera.height);
    if (col < 0 || row < 0 || col >= kGridCols || row >= kGridRows) continue;
    f.grid[static_cast<std::size_t>(row * kGridCols + col)].push_back(i);
  }
  return f;
}

}  // namespace rdh::map
