#include "rdh/ffi/optim.h"

#include "convert.h"
#include "rdh/ffi/guard.h"
#include "rdh/optim/pose_optimizer.h"
#include "rdhslam/src/ffi.rs.h"

#include <stdexcept>
#include <vector>

namespace rdh::ffi {

PoseResult optimize_pose(rust::Slice<const PoseObservation> observations,
                         const PinholeParams& camera, const PoseVector& initial,
                         const PoseOptimSettings& settings) {
  return guarded("optimize_pose", [&] {
    std::vector<rdh::optim::PoseObservation> obs;
    obs.reserve(observations.size());
    for (const auto& o : observations) obs.push_back(to_observation(o));
    rdh::optim::PoseOptimSettings s;
    s.rounds = settings.rounds;
    s.iterations_per_round = settings.iterations_per_round;
    s.chi2_mono = settings.chi2_mono;
    s.chi2_stereo = settings.chi2_stereo;
    s.robust = settings.robust;
    s.bf = settings.bf;
    s.disparity_weight = settings.disparity_weight;
    const auto r = rdh::optim::optimize_pose(obs, to_pinhole(camera), to_pose(initial), s);
    PoseResult out;
    out.cam_from_world = from_pose(r.cam_from_world);
    out.inliers.reserve(r.inliers.size());
    for (bool b : r.inliers) out.inliers.push_back(b);
    out.n_inliers = static_cast<std::size_t>(r.n_inliers);
    out.final_cost = r.final_cost;
    out.inlier_chi2 = r.inlier_chi2;
    return out;
  });
}

}  // namespace rdh::ffi
