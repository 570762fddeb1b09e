#include "rdh/loop/se3_ransac.h"

#include <Eigen/Geometry>

#include <limits>
#include <random>
#include <stdexcept>

namespace rdh::loop {
namespace {

/// Three points too close to a line give an ill-conditioned rotation.
constexpr double kMinTriangleArea = 1e-4;  // m^2

double chi2_of(const Correspondence3d& m, const map::Isometry& cam_from_world,
               const optim::Pinhole& cam, double bf) {
  const Eigen::Vector3d p = cam_from_world * m.in_world;
  if (!(p.z() > 0.05)) return std::numeric_limits<double>::infinity();
  const double u = cam.fx * p.x() / p.z() + cam.cx;
  const double v = cam.fy * p.y() / p.z() + cam.cy;
  const double ur = u - bf / p.z();
  const Eigen::Vector3d e(m.uvr.x() - u, m.uvr.y() - v, m.uvr.z() - ur);
  return e.squaredNorm() / (m.sigma * m.sigma);
}

int count_inliers(const std::vector<Correspondence3d>& matches, const map::Isometry& t,
                  const optim::Pinhole& cam, const Se3RansacSettings& s,
                  std::vector<bool>& inliers) {
  inliers.assign(matches.size(), false);
  int n = 0;
  for (std::size_t i = 0; i < matches.size(); ++i) {
    if (chi2_of(matches[i], t, cam, s.bf) <= s.chi2) {
      inliers[i] = true;
      ++n;
    }
  }
  return n;
}

map::Isometry fit(const std::vector<Correspondence3d>& matches, const std::vector<bool>& use) {
  std::vector<Eigen::Vector3d> from;
  std::vector<Eigen::Vector3d> to;
  for (std::size_t i = 0; i < matches.size(); ++i) {
    if (!use[i]) continue;
    from.push_back(matches[i].in_world);
    to.push_back(matches[i].in_camera);
  }
  return rigid_transform(from, to);
}

}  // namespace

map::Isometry rigid_transform(const std::vector<Eigen::Vector3d>& from,
                              const std::vector<Eigen::Vector3d>& to) {
  if (from.size() != to.size() || from.size() < 3) {
    throw std::invalid_argument("rigid_transform: needs at least 3 point pairs of equal count");
  }
  Eigen::Matrix3Xd a(3, from.size());
  Eigen::Matrix3Xd b(3, to.size());
  for (std::size_t i = 0; i < from.size(); ++i) {
    a.col(static_cast<Eigen::Index>(i)) = from[i];
    b.col(static_cast<Eigen::Index>(i)) = to[i];
  }
  map::Isometry t;
  t.matrix() = Eigen::umeyama(a, b, false);
  return t;
}

Se3RansacResult se3_ransac(const std::vector<Correspondence3d>& matches,
                           const optim::Pinhole& camera, const Se3RansacSettings& s) {
  if (s.iterations < 1 || !(s.chi2 > 0) || s.min_inliers < 3 || !(s.bf > 0)) {
    throw std::invalid_argument(
        "se3_ransac: iterations >= 1, chi2 > 0, min_inliers >= 3 and bf > 0 are required");
  }
  Se3RansacResult best;
  if (matches.size() < static_cast<std::size_t>(s.min_inliers)) return best;
  std::mt19937 rng(s.seed);
  std::uniform_int_distribution<std::size_t> pick(0, matches.size() - 1);
  std::vector<bool> inliers;
  for (int it = 0; it < s.iterations; ++it) {
    const std::size_t i = pick(rng);
    const std::size_t j = pick(rng);
    const std::size_t k = pick(rng);
    if (i == j || j == k || i == k) continue;
    const Eigen::Vector3d& a = matches[i].in_world;
    const double area = 0.5 * (matches[j].in_world - a).cross(matches[k].in_world - a).norm();
    if (area < kMinTriangleArea) continue;
    std::vector<bool> sample(matches.size(), false);
    sample[i] = sample[j] = sample[k] = true;
    const map::Isometry t = fit(matches, sample);
    const int n = count_inliers(matches, t, camera, s, inliers);
    if (n > best.n_inliers) {
      best.n_inliers = n;
      best.cam_from_world = t;
      best.inliers = inliers;
    }
  }
  if (best.n_inliers < s.min_inliers) {
    // Not found; the best count stays so callers can report how close it came.
    Se3RansacResult none;
    none.n_inliers = best.n_inliers;
    return none;
  }
  // Re-estimate on all inliers; keep the refit only when it does not lose inliers.
  const map::Isometry refit = fit(matches, best.inliers);
  const int n = count_inliers(matches, refit, camera, s, inliers);
  if (n >= best.n_inliers) {
    best.cam_from_world = refit;
    best.inliers = inliers;
    best.n_inliers = n;
  }
  best.found = true;
  return best;
}

}  // namespace rdh::loop
