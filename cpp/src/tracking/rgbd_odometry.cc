#include "rdh/tracking/rgbd_odometry.h"

#include "rdh/orb/extractor.h"
#include "rdh/orb/matcher.h"

#include <ceres/rotation.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace rdh::tracking {
namespace {

void check_settings(const optim::Pinhole& cam, const OdometrySettings& s) {
  const auto bad = [](const std::string& m) {
    throw std::invalid_argument("RGB-D odometry settings: " + m);
  };
  if (!(cam.fx > 0 && cam.fy > 0 && std::isfinite(cam.fx) && std::isfinite(cam.fy) &&
        std::isfinite(cam.cx) && std::isfinite(cam.cy))) {
    bad("camera intrinsics must be finite with fx, fy > 0");
  }
  if (!(s.bf > 0 && std::isfinite(s.bf))) bad("bf must be finite and > 0");
  if (!(s.min_depth > 0 && s.max_depth > s.min_depth && std::isfinite(s.max_depth))) {
    bad("depth range must satisfy 0 < min_depth < max_depth < inf");
  }
  if (!(s.match_ratio > 0 && s.match_ratio <= 1)) bad("match_ratio must be in (0, 1]");
  if (s.match_max_distance < 0 || s.match_max_distance > 256) {
    bad("match_max_distance must be in 0..=256");
  }
  if (!(s.pnp_reprojection_px > 0) || s.pnp_iterations < 1 ||
      !(s.pnp_confidence > 0 && s.pnp_confidence < 1)) {
    bad("PnP settings need a threshold > 0, iterations >= 1 and confidence in (0, 1)");
  }
  if (s.min_inliers < 6) bad("min_inliers must be >= 6");
}

// p_w = R^T (p_c - t) for T_c_w = [aa, t].
cv::Point3d to_world(const optim::PoseVector& cam_from_world, const double p_c[3]) {
  const double minus_aa[3] = {-cam_from_world[0], -cam_from_world[1], -cam_from_world[2]};
  const double shifted[3] = {p_c[0] - cam_from_world[3], p_c[1] - cam_from_world[4],
                             p_c[2] - cam_from_world[5]};
  double p_w[3];
  ceres::AngleAxisRotatePoint(minus_aa, shifted, p_w);
  return {p_w[0], p_w[1], p_w[2]};
}

}  // namespace

RgbdOdometry::RgbdOdometry(const optim::Pinhole& camera, const orb::OrbSettings& orb,
                           const OdometrySettings& settings)
    : camera_(camera), orb_(orb), settings_(settings) {
  orb::validate(orb_);
  check_settings(camera_, settings_);
}

OdometryStep RgbdOdometry::track(const cv::Mat& gray, const cv::Mat& depth, const cv::Mat& mask) {
  if (depth.type() != CV_32FC1 || depth.size() != gray.size()) {
    throw std::invalid_argument("RGB-D odometry: depth must be CV_32F metres of the grey size");
  }
  const orb::Features f = orb::extract_orb(gray, mask, orb_);
  const std::size_t n = f.keypoints.size();
  std::vector<double> z(n, 0.0);
  OdometryStep step;
  step.n_features = n;
  for (std::size_t i = 0; i < n; ++i) {
    z[i] = depth_at(depth, f.keypoints[i].x, f.keypoints[i].y, settings_.min_depth,
                    settings_.max_depth);
    if (z[i] > 0) ++step.n_with_depth;
  }

  optim::PoseVector pose = cam_from_world_;
  if (initialised_) {
    const auto matches = orb::match_brute_force(
        reference_.descriptors.data(), reference_.points_in_world.size(), f.descriptors.data(), n,
        orb::MatchOptions{settings_.match_max_distance, settings_.match_ratio, false, false, 0});
    step.n_matches = matches.size();
    if (matches.size() >= static_cast<std::size_t>(settings_.min_inliers)) {
      std::vector<cv::Point3d> object;
      std::vector<cv::Point2d> image;
      std::vector<optim::PoseObservation> obs;
      for (const auto& m : matches) {
        const auto& kp = f.keypoints[m.train];
        const cv::Point3d& p = reference_.points_in_world[m.query];
        object.push_back(p);
        image.emplace_back(kp.x, kp.y);
        optim::PoseObservation o;
        o.point_in_world = {p.x, p.y, p.z};
        o.pixel = {kp.x, kp.y};
        o.sigma = std::pow(orb_.scale_factor, kp.level);
        if (z[m.train] > 0) {
          o.stereo = true;
          o.u_right = kp.x - settings_.bf / z[m.train];
        }
        obs.push_back(o);
      }
      step.n_pnp_inliers = pnp_ransac(object, image, camera_, settings_, pose);
      optim::PoseOptimSettings ps;
      ps.bf = settings_.bf;
      const auto r = optim::optimize_pose(obs, camera_, pose, ps);
      step.n_inliers = static_cast<std::size_t>(r.n_inliers);
      if (r.n_inliers >= settings_.min_inliers) {
        pose = r.cam_from_world;
        step.tracked = true;
      }
    }
  } else if (step.n_with_depth >= static_cast<std::size_t>(settings_.min_inliers)) {
    pose = {0, 0, 0, 0, 0, 0};
    step.tracked = true;
    step.initialised = true;
    initialised_ = true;
  }

  if (step.tracked) {
    cam_from_world_ = pose;
    reference_.points_in_world.clear();
    reference_.descriptors.clear();
    for (std::size_t i = 0; i < n; ++i) {
      if (z[i] <= 0) continue;
      const auto& kp = f.keypoints[i];
      const double p_c[3] = {(kp.x - camera_.cx) * z[i] / camera_.fx,
                             (kp.y - camera_.cy) * z[i] / camera_.fy, z[i]};
      reference_.points_in_world.push_back(to_world(pose, p_c));
      const auto* d = f.descriptors.data() + orb::kDescriptorBytes * i;
      reference_.descriptors.insert(reference_.descriptors.end(), d, d + orb::kDescriptorBytes);
    }
  }
  step.cam_from_world = cam_from_world_;
  return step;
}

}  // namespace rdh::tracking
