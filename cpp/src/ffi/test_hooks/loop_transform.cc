// The loop transform's SE(3) RANSAC on given 3D-3D pairs (the pixels of the camera points are
// their projections).
#include "../convert.h"
#include "rdh/ffi/guard.h"
#include "rdh/ffi/test_hooks.h"
#include "rdh/loop/se3_ransac.h"
#include "rdh/map/se3.h"
#include "rdhslam/src/ffi.rs.h"

#include <stdexcept>
#include <string>
#include <vector>

namespace rdh::ffi {

RigidFitResult fit_loop_transform(rust::Slice<const Vec3> in_camera,
                                  rust::Slice<const Vec3> in_world, const PinholeParams& camera,
                                  double bf) {
  return guarded("fit_loop_transform", [&] {
    if (in_camera.size() != in_world.size()) {
      throw std::invalid_argument("fit_loop_transform: point lists differ in length");
    }
    const auto cam = to_pinhole(camera);
    std::vector<rdh::loop::Correspondence3d> pairs;
    for (std::size_t i = 0; i < in_camera.size(); ++i) {
      rdh::loop::Correspondence3d c;
      c.in_camera = {in_camera[i].x, in_camera[i].y, in_camera[i].z};
      c.in_world = {in_world[i].x, in_world[i].y, in_world[i].z};
      if (!(c.in_camera.z() > 0)) {
        throw std::invalid_argument("fit_loop_transform: camera point " + std::to_string(i) +
                                    " is not in front of the camera");
      }
      const double u = cam.fx * c.in_camera.x() / c.in_camera.z() + cam.cx;
      const double v = cam.fy * c.in_camera.y() / c.in_camera.z() + cam.cy;
      c.uvr = {u, v, u - bf / c.in_camera.z()};
      pairs.push_back(c);
    }
    rdh::loop::Se3RansacSettings s;
    s.bf = bf;
    const auto r = rdh::loop::se3_ransac(pairs, cam, s);
    RigidFitResult out;
    out.found = r.found;
    out.n_inliers = static_cast<std::size_t>(r.n_inliers);
    out.cam_from_world = from_pose(rdh::map::to_pose_vector(r.cam_from_world));
    for (bool b : r.inliers) out.inliers.push_back(b);
    return out;
  });
}

}  // namespace rdh::ffi
