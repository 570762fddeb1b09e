#include "rdh/tracking/rgbd_odometry.h"

#include <opencv2/calib3d.hpp>

#include <cmath>

namespace rdh::tracking {

double depth_at(const cv::Mat& depth, float x, float y, double min_depth, double max_depth) {
  const int u = static_cast<int>(std::lround(x));
  const int v = static_cast<int>(std::lround(y));
  if (u < 0 || v < 0 || u >= depth.cols || v >= depth.rows) return 0.0;
  const double z = depth.at<float>(v, u);
  return (std::isfinite(z) && z >= min_depth && z <= max_depth) ? z : 0.0;
}

std::size_t count_reprojection_inliers(const std::vector<cv::Point3d>& points_in_world,
                                       const std::vector<cv::Point2d>& pixels,
                                       const optim::Pinhole& camera, const optim::PoseVector& pose,
                                       double threshold_px) {
  const double t2 = threshold_px * threshold_px;
  std::size_t n = 0;
  for (std::size_t i = 0; i < points_in_world.size() && i < pixels.size(); ++i) {
    const double p_w[3] = {points_in_world[i].x, points_in_world[i].y, points_in_world[i].z};
    double p_c[3];
    optim::transform_point(pose.data(), p_w, p_c);
    if (!(p_c[2] > optim::kMinDepth)) continue;
    const double du = camera.fx * p_c[0] / p_c[2] + camera.cx - pixels[i].x;
    const double dv = camera.fy * p_c[1] / p_c[2] + camera.cy - pixels[i].y;
    if (du * du + dv * dv <= t2) ++n;
  }
  return n;
}

std::size_t pnp_ransac(const std::vector<cv::Point3d>& points_in_world,
                       const std::vector<cv::Point2d>& pixels, const optim::Pinhole& camera,
                       const OdometrySettings& settings, optim::PoseVector& pose) {
  if (points_in_world.size() < 6 || points_in_world.size() != pixels.size()) return 0;
  const cv::Matx33d k(camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0);
  cv::Mat rvec;
  cv::Mat tvec;
  std::vector<int> inliers;
  // EPnP inside RANSAC, no extrinsic guess: OpenCV's final iterative refinement from a guess
  // can diverge while still reporting the RANSAC inlier count.
  const bool ok =
      cv::solvePnPRansac(points_in_world, pixels, k, cv::noArray(), rvec, tvec, false,
                         settings.pnp_iterations, static_cast<float>(settings.pnp_reprojection_px),
                         settings.pnp_confidence, inliers, cv::SOLVEPNP_EPNP);
  if (!ok || inliers.empty() || rvec.total() != 3 || tvec.total() != 3) return 0;
  rvec.convertTo(rvec, CV_64F);
  tvec.convertTo(tvec, CV_64F);
  const optim::PoseVector candidate = {rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2),
                                       tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)};
  for (double v : candidate) {
    if (!std::isfinite(v)) return 0;
  }
  // Trust the result only as far as it explains the data: recount its inliers, and keep the
  // guess when the guess explains more.
  const std::size_t n_candidate = count_reprojection_inliers(
      points_in_world, pixels, camera, candidate, settings.pnp_reprojection_px);
  const std::size_t n_guess = count_reprojection_inliers(points_in_world, pixels, camera, pose,
                                                         settings.pnp_reprojection_px);
  if (n_candidate < n_guess) return 0;
  pose = candidate;
  return n_candidate;
}

}  // namespace rdh::tracking
