// The sparse map (ORB-SLAM2's design, our code): keyframes with their features and pose, map
// points with their observations, the covisibility graph (an edge between two keyframes that
// see at least `kCovisibilityMin` common points, weighted by that count) and the spanning tree
// (each keyframe's parent is its strongest covisible keyframe when it joined).
//
// Objects are addressed by id and stored in ordered maps, so every iteration is in id order and
// a run is repeatable. A culled keyframe stays in the map marked bad, with its pose relative to
// its parent frozen, so frames tracked against it still have a pose. A bad point is erased.
#pragma once

#include "rdh/map/features.h"
#include "rdh/map/se3.h"
#include "rdh/place/bow.h"
#include "rdh/place/keyframe_database.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <set>
#include <vector>

namespace rdh::map {

using Id = long;
constexpr Id kNone = -1;

/// Edges with fewer shared points are not covisibility edges.
constexpr int kCovisibilityMin = 15;

/// A keyframe.
struct KeyFrame {
  Id id = kNone;
  /// Index of the tracked frame it was made from.
  long frame_index = 0;
  double timestamp = 0.0;
  Isometry cam_from_world = Isometry::Identity();
  FrameFeatures features;
  /// Map point of each keypoint, kNone when none.
  std::vector<Id> points;
  /// Covisible keyframe -> shared points (edges of weight >= kCovisibilityMin, or the single
  /// strongest when none reaches it).
  std::map<Id, int> connections;
  /// Covisible keyframes by decreasing weight (ties by id).
  std::vector<Id> ordered_connections;
  Id parent = kNone;
  std::set<Id> children;
  bool bad = false;
  /// The map it belongs to: the tracker starts a new map when it stays lost, and loop closing
  /// merges two maps when it finds a place both have seen (the later map takes the earlier
  /// one's number).
  long map_id = 0;
  /// It started a map after a lost stretch: its parent is the last keyframe before the gap and
  /// their relative pose only the motion model's guess. While the two sides are different maps
  /// the essential graph gives that parent edge little weight (a merge moves the new map
  /// rather than bending the old one) and culling keeps it.
  bool bridges_gap = false;
  /// The first keyframe of a map started after a lost stretch, until that map merges: bundle
  /// adjustments hold it fixed, as they hold the first keyframe of the first map (the gauge).
  bool anchors_map = false;
  /// Bag of words and direct index (empty when the system runs without a vocabulary).
  place::BowVector bow;
  place::FeatureVector bow_features;
  /// T_c_p frozen when the keyframe was culled.
  Isometry cam_from_parent = Isometry::Identity();
  /// Markers so local-map and BA passes visit each keyframe once.
  long track_reference_frame = -1;
  Id local_ba_for = kNone;
  Id fixed_ba_for = kNone;

  Eigen::Vector3d camera_center() const { return cam_from_world.inverse().translation(); }
  /// The keypoint lifted to the world with its depth (requires depth > 0).
  Eigen::Vector3d unproject_world(std::size_t i) const {
    return cam_from_world.inverse() * features.unproject(i);
  }
  int tracked_points(int min_observations) const;
};

/// A map point.
struct MapPoint {
  Id id = kNone;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  /// The observation descriptor with the least median distance to the others.
  std::array<std::uint8_t, orb::kDescriptorBytes> descriptor{};
  /// Keyframe -> keypoint index.
  std::map<Id, std::size_t> observations;
  /// Mean viewing direction (unit).
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  /// Scale-invariance range, metres.
  double min_distance = 0.0;
  double max_distance = 0.0;
  Id reference_keyframe = kNone;
  Id first_keyframe = kNone;
  /// Frames in whose view it was predicted, and frames where it was matched.
  int visible = 1;
  int found = 1;
  /// Made from a keypoint the thermal camera did not see (settings `Mask.unknown:
  /// geometric_check`): it might lie on a person, so it steers neither pose optimisation nor
  /// bundle adjustment until enough frames have found it where a static point would be.
  bool unverified = false;
  /// Frames whose pose (from verified points) put it within / outside the chi-square bound.
  int consistent = 0;
  int inconsistent = 0;
  /// Markers for the tracker.
  long last_frame_seen = -1;
  long track_reference_frame = -1;
  Id fuse_candidate_for = kNone;
  Id local_ba_for = kNone;

  double found_ratio() const { return static_cast<double>(found) / std::max(visible, 1); }
  /// Pyramid level a point seen at `distance` should appear at.
  int predict_level(double distance, int n_levels, double log_scale) const;
};

/// Keyframes and map points.
class Map {
 public:
  /// Add a keyframe (its id is assigned) and return it.
  KeyFrame& add_keyframe(KeyFrame keyframe);
  /// A new point seen by keypoint `index` of `keyframe` (observation added).
  MapPoint& add_point(const Eigen::Vector3d& position, Id keyframe, std::size_t index);

  KeyFrame* keyframe(Id id);
  const KeyFrame* keyframe(Id id) const;
  /// nullptr for an erased point.
  MapPoint* point(Id id);
  const MapPoint* point(Id id) const;

  void add_observation(Id point, Id keyframe, std::size_t index);
  /// Removes the observation; a point left with fewer than 2 observations... is kept only if it
  /// still has one (RGB-D points are born with one); with none it is erased.
  void erase_observation(Id point, Id keyframe);
  /// Remove the point from every keyframe and from the map.
  void erase_point(Id point);
  /// Move all observations of `old_point` to `new_point` (where the keyframe has no observation
  /// of it yet) and erase `old_point`.
  void replace_point(Id old_point, Id new_point);

  /// Recompute a point's descriptor, or its normal and distance range, from its observations.
  void update_descriptor(Id point);
  void update_normal_and_depth(Id point);

  /// Recompute a keyframe's covisibility edges (both directions) and, on first connection, its
  /// spanning-tree parent.
  void update_connections(Id keyframe);
  /// Up to `n` strongest covisible keyframes (all when n == 0), good ones only.
  std::vector<Id> best_covisibles(Id keyframe, std::size_t n) const;
  /// Mark a keyframe bad: drop its observations and edges, give its children new parents,
  /// freeze its pose relative to its parent.
  void cull_keyframe(Id keyframe);
  /// Re-express map `from`'s keyframes and points in map `into`'s world (`into_from_from` maps
  /// `from`'s world coordinates to `into`'s) and give them `into`'s number: its first keyframe
  /// no longer anchors a map nor bridges a gap, since the two maps' relative pose is now known.
  void move_map(long from, long into, const Isometry& into_from_from);
  /// T_c_w of a keyframe following frozen parents through culled ones.
  Isometry keyframe_pose(Id keyframe) const;

  const std::map<Id, KeyFrame>& keyframes() const { return keyframes_; }
  const std::map<Id, MapPoint>& points() const { return points_; }
  std::size_t good_keyframes() const;
  /// Counts the corrections that move many poses at once (loop correction, global BA), so a
  /// solve on a copy can tell that its starting poses went stale.
  std::uint64_t pose_epoch() const { return pose_epoch_; }
  void bump_pose_epoch() { ++pose_epoch_; }
  /// Place recognition index of the keyframes with a BoW vector (kept in step by
  /// add_keyframe and cull_keyframe).
  const place::KeyframeDatabase& database() const { return database_; }

  // --- Map files (rdh/map/map_io.h; defined in map_io.cc) ---
  /// The ids the next keyframe and the next point will get.
  Id next_keyframe_id() const { return next_keyframe_; }
  Id next_point_id() const { return next_point_; }
  /// Fill an empty map with loaded keyframes and points: ids kept, new ids continue from
  /// `next_keyframe` / `next_point`, covisibility order and the place-recognition index rebuilt
  /// (from the keyframes' BoW vectors). Throws std::logic_error when the map is not empty.
  void restore(std::map<Id, KeyFrame> keyframes, std::map<Id, MapPoint> points, Id next_keyframe,
               Id next_point);

 private:
  void erase_connection(Id keyframe, Id other);
  void sort_connections(KeyFrame& kf);

  std::map<Id, KeyFrame> keyframes_;
  std::map<Id, MapPoint> points_;
  place::KeyframeDatabase database_;
  Id next_keyframe_ = 0;
  Id next_point_ = 0;
  std::uint64_t pose_epoch_ = 0;
};

}  // namespace rdh::map
