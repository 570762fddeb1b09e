#include "rdh/map/ba_problem.h"

namespace rdh::map {

optim::BaPose ba_pose(const KeyFrame& keyframe, bool fixed) {
  optim::BaPose p;
  p.cam_from_world = to_pose_vector(keyframe.cam_from_world);
  p.fixed = fixed;
  return p;
}

optim::BaObservation ba_observation(const KeyFrame& keyframe, std::size_t index, std::size_t pose,
                                    std::size_t point) {
  const auto& f = keyframe.features;
  optim::BaObservation o;
  o.pose = pose;
  o.point = point;
  o.pixel = {f.keys[index].x, f.keys[index].y};
  o.sigma = f.scales[static_cast<std::size_t>(f.keys[index].level)];
  if (f.u_right[index] >= 0) {
    o.stereo = true;
    o.u_right = f.u_right[index];
  }
  return o;
}

}  // namespace rdh::map
