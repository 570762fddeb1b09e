#include "rdh/ffi/ba.h"

#include "convert.h"
#include "rdh/ffi/guard.h"
#include "rdh/optim/bundle_adjustment.h"
#include "rdhslam/src/ffi.rs.h"

#include <stdexcept>
#include <vector>

namespace rdh::ffi {

BaResult bundle_adjust(rust::Slice<const BaPose> poses, rust::Slice<const Vec3> points_in_world,
                       rust::Slice<const BaObservation> observations, const PinholeParams& camera,
                       const BaSettings& settings) {
  return guarded("bundle_adjust", [&] {
    std::vector<rdh::optim::BaPose> ps;
    ps.reserve(poses.size());
    for (const auto& p : poses) {
      rdh::optim::BaPose q;
      q.cam_from_world = to_pose(p.cam_from_world);
      q.fixed = p.fixed;
      ps.push_back(q);
    }
    std::vector<Eigen::Vector3d> pts;
    pts.reserve(points_in_world.size());
    for (const auto& p : points_in_world) pts.emplace_back(p.x, p.y, p.z);
    std::vector<rdh::optim::BaObservation> obs;
    obs.reserve(observations.size());
    for (const auto& o : observations) {
      rdh::optim::BaObservation q;
      q.pose = o.pose;
      q.point = o.point;
      q.pixel = {o.u, o.v};
      q.stereo = o.stereo;
      q.u_right = o.u_right;
      q.sigma = o.sigma;
      obs.push_back(q);
    }
    rdh::optim::BaSettings s;
    s.iterations_first = settings.iterations_first;
    s.iterations_second = settings.iterations_second;
    s.single_round = settings.single_round;
    s.chi2_mono = settings.chi2_mono;
    s.chi2_stereo = settings.chi2_stereo;
    s.bf = settings.bf;
    s.disparity_weight = settings.disparity_weight;
    s.single_thread = settings.deterministic;

    const auto r = rdh::optim::bundle_adjust(ps, pts, obs, to_pinhole(camera), s);
    BaResult out;
    out.cam_from_world.reserve(r.cam_from_world.size());
    for (const auto& p : r.cam_from_world) out.cam_from_world.push_back(from_pose(p));
    out.points_in_world.reserve(r.points_in_world.size());
    for (const auto& p : r.points_in_world) {
      out.points_in_world.push_back(Vec3{p.x(), p.y(), p.z()});
    }
    out.inliers.reserve(r.inliers.size());
    for (bool b : r.inliers) out.inliers.push_back(b);
    out.n_inliers = static_cast<std::size_t>(r.n_inliers);
    out.initial_cost = r.initial_cost;
    out.final_cost = r.final_cost;
    return out;
  });
}

}  // namespace rdh::ffi
