// Local mapping's triangulation between two keyframes given as keypoints, descriptors, depth
// and pose, in an otherwise empty map.
#include "../convert.h"
#include "rdh/ffi/guard.h"
#include "rdh/ffi/test_hooks.h"
#include "rdh/map/map.h"
#include "rdh/map/se3.h"
#include "rdh/mapping/triangulation.h"
#include "rdhslam/src/ffi.rs.h"

#include <stdexcept>
#include <string>
#include <vector>

namespace rdh::ffi {
namespace {

rdh::map::Id add_keyframe(rdh::map::Map& map, const rdh::slam::SlamSettings& s,
                          const TriangulationView& v, const char* name) {
  const std::size_t n = v.keypoints.size();
  if (v.descriptors.size() != n * rdh::orb::kDescriptorBytes || v.depth.size() != n) {
    throw std::invalid_argument(
        std::string("keyframe ") + name + ": " + std::to_string(n) + " keypoints need " +
        std::to_string(n * rdh::orb::kDescriptorBytes) +
        " descriptor bytes and as many depths, got " + std::to_string(v.descriptors.size()) +
        " and " + std::to_string(v.depth.size()));
  }
  rdh::orb::Features f;
  f.keypoints.reserve(n);
  for (const auto& k : v.keypoints) {
    if (k.level < 0 || k.level >= s.orb.n_levels) {
      throw std::invalid_argument(std::string("keyframe ") + name + ": keypoint level " +
                                  std::to_string(k.level) + " outside the pyramid's " +
                                  std::to_string(s.orb.n_levels) + " levels");
    }
    rdh::orb::Keypoint q;
    q.x = k.x;
    q.y = k.y;
    q.level = k.level;
    q.angle = k.angle;
    q.response = k.response;
    q.size = k.size;
    f.keypoints.push_back(q);
  }
  f.descriptors.assign(v.descriptors.begin(), v.descriptors.end());
  const std::vector<float> depth(v.depth.begin(), v.depth.end());
  rdh::map::KeyFrame kf;
  kf.cam_from_world = rdh::map::from_pose_vector(to_pose(v.cam_from_world));
  kf.features = rdh::map::make_features(std::move(f), depth, s.camera, s.orb);
  kf.points.assign(n, rdh::map::kNone);
  return map.add_keyframe(std::move(kf)).id;
}

}  // namespace

TriangulationOutcome triangulate_keyframe_pair(const SlamSettings& settings,
                                               const TriangulationView& a,
                                               const TriangulationView& b) {
  return guarded("triangulate_keyframe_pair", [&] {
    const rdh::slam::SlamSettings s = to_settings(settings);
    rdh::slam::validate(s);
    rdh::map::Map map;
    const rdh::map::Id ia = add_keyframe(map, s, a, "a");
    const rdh::map::Id ib = add_keyframe(map, s, b, "b");
    rdh::mapping::TriangulationResult r;
    rdh::mapping::triangulate_pair(map, ia, ib, rdh::mapping::TriangulationSettings{}, r);
    TriangulationOutcome out;
    out.pairs = r.pairs;
    out.matches = r.matches;
    out.triangulated = r.triangulated;
    out.from_depth = r.from_depth;
    for (std::size_t k = 0; k < r.created.size(); ++k) {
      const rdh::map::MapPoint* p = map.point(r.created[k]);
      if (p == nullptr) continue;
      TriangulatedPoint t;
      t.triangulated = r.created_by_triangulation[k];
      t.index_a = p->observations.at(ia);
      t.index_b = p->observations.at(ib);
      t.position = Vec3{p->position.x(), p->position.y(), p->position.z()};
      out.points.push_back(t);
    }
    return out;
  });
}

}  // namespace rdh::ffi
