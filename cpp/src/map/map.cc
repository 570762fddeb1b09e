#include "rdh/map/map.h"

#include "rdh/orb/matcher.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace rdh::map {

int KeyFrame::tracked_points(int /*min_observations*/) const {
  int n = 0;
  for (Id p : points) n += p != kNone ? 1 : 0;
  return n;
}

int MapPoint::predict_level(double distance, int n_levels, double log_scale) const {
  if (!(distance > 0) || !(log_scale > 0)) return 0;
  const double ratio = max_distance / distance;
  const int level = static_cast<int>(std::ceil(std::log(ratio) / log_scale));
  return std::clamp(level, 0, n_levels - 1);
}

KeyFrame& Map::add_keyframe(KeyFrame keyframe) {
  keyframe.id = next_keyframe_++;
  if (keyframe.points.size() != keyframe.features.size()) {
    keyframe.points.assign(keyframe.features.size(), kNone);
  }
  const Id id = keyframe.id;
  // Keyframes made with a vocabulary carry a BoW vector; they become findable by place.
  if (!keyframe.bow.empty()) database_.add(id, keyframe.bow);
  return keyframes_.emplace(id, std::move(keyframe)).first->second;
}

MapPoint& Map::add_point(const Eigen::Vector3d& position, Id keyframe, std::size_t index) {
  KeyFrame* kf = this->keyframe(keyframe);
  if (kf == nullptr || index >= kf->features.size()) {
    throw std::invalid_argument("Map::add_point: keyframe " + std::to_string(keyframe) +
                                " has no keypoint " + std::to_string(index));
  }
  MapPoint p;
  p.id = next_point_++;
  p.position = position;
  p.reference_keyframe = keyframe;
  p.first_keyframe = keyframe;
  const Id id = p.id;
  MapPoint& stored = points_.emplace(id, std::move(p)).first->second;
  add_observation(id, keyframe, index);
  update_descriptor(id);
  update_normal_and_depth(id);
  return stored;
}

KeyFrame* Map::keyframe(Id id) {
  auto it = keyframes_.find(id);
  return it == keyframes_.end() ? nullptr : &it->second;
}
const KeyFrame* Map::keyframe(Id id) const {
  auto it = keyframes_.find(id);
  return it == keyframes_.end() ? nullptr : &it->second;
}
MapPoint* Map::point(Id id) {
  auto it = points_.find(id);
  return it == points_.end() ? nullptr : &it->second;
}
const MapPoint* Map::point(Id id) const {
  auto it = points_.find(id);
  return it == points_.end() ? nullptr : &it->second;
}

std::size_t Map::good_keyframes() const {
  std::size_t n = 0;
  for (const auto& [id, kf] : keyframes_) n += kf.bad ? 0 : 1;
  return n;
}

void Map::add_observation(Id point, Id keyframe, std::size_t index) {
  MapPoint* p = this->point(point);
  KeyFrame* kf = this->keyframe(keyframe);
  if (p == nullptr || kf == nullptr || index >= kf->points.size()) return;
  if (p->observations.count(keyframe) != 0) return;
  p->observations[keyframe] = index;
  kf->points[index] = point;
}

void Map::erase_observation(Id point, Id keyframe) {
  MapPoint* p = this->point(point);
  if (p == nullptr) return;
  auto it = p->observations.find(keyframe);
  if (it == p->observations.end()) return;
  if (KeyFrame* kf = this->keyframe(keyframe);
      kf != nullptr && it->second < kf->points.size() && kf->points[it->second] == point) {
    kf->points[it->second] = kNone;
  }
  p->observations.erase(it);
  // A depth-backed point seen by one keyframe only carries no more than that keyframe's own
  // measurement: ORB-SLAM2 drops it, and so do we once it has lost a second observer.
  if (p->observations.size() < 2) {
    erase_point(point);
    return;
  }
  if (p->reference_keyframe == keyframe) p->reference_keyframe = p->observations.begin()->first;
  update_descriptor(point);
  update_normal_and_depth(point);
}

void Map::erase_point(Id point) {
  MapPoint* p = this->point(point);
  if (p == nullptr) return;
  for (const auto& [kf_id, index] : p->observations) {
    KeyFrame* kf = this->keyframe(kf_id);
    if (kf != nullptr && index < kf->points.size() && kf->points[index] == point) {
      kf->points[index] = kNone;
    }
  }
  points_.erase(point);
}

void Map::replace_point(Id old_point, Id new_point) {
  if (old_point == new_point) return;
  MapPoint* old_p = this->point(old_point);
  MapPoint* new_p = this->point(new_point);
  if (old_p == nullptr || new_p == nullptr) return;
  const auto observations = old_p->observations;
  new_p->visible += old_p->visible;
  new_p->found += old_p->found;
  // One verified view of the place is enough: the merged point is verified when either was.
  if (new_p->unverified && !old_p->unverified) new_p->unverified = false;
  new_p->consistent += old_p->consistent;
  new_p->inconsistent += old_p->inconsistent;
  for (const auto& [kf_id, index] : observations) {
    KeyFrame* kf = this->keyframe(kf_id);
    if (kf == nullptr || index >= kf->points.size()) continue;
    kf->points[index] = kNone;
    if (new_p->observations.count(kf_id) == 0) {
      new_p->observations[kf_id] = index;
      kf->points[index] = new_point;
    }
  }
  points_.erase(old_point);
  update_descriptor(new_point);
  update_normal_and_depth(new_point);
}

void Map::update_descriptor(Id point) {
  MapPoint* p = this->point(point);
  if (p == nullptr || p->observations.empty()) return;
  std::vector<const std::uint8_t*> ds;
  for (const auto& [kf_id, index] : p->observations) {
    const KeyFrame* kf = keyframe(kf_id);
    if (kf != nullptr && !kf->bad && index < kf->features.size()) {
      ds.push_back(kf->features.descriptor(index));
    }
  }
  if (ds.empty()) return;
  const std::size_t n = ds.size();
  std::size_t best = 0;
  int best_median = std::numeric_limits<int>::max();
  std::vector<int> row(n);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < n; ++j) row[j] = i == j ? 0 : orb::hamming256(ds[i], ds[j]);
    std::nth_element(row.begin(), row.begin() + static_cast<long>((n - 1) / 2), row.end());
    const int median = row[(n - 1) / 2];
    if (median < best_median) {
      best_median = median;
      best = i;
    }
  }
  std::copy(ds[best], ds[best] + orb::kDescriptorBytes, p->descriptor.begin());
}

void Map::update_normal_and_depth(Id point) {
  MapPoint* p = this->point(point);
  if (p == nullptr || p->observations.empty()) return;
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  int n = 0;
  for (const auto& [kf_id, index] : p->observations) {
    const KeyFrame* kf = keyframe(kf_id);
    if (kf == nullptr || kf->bad) continue;
    const Eigen::Vector3d d = p->position - kf->camera_center();
    if (d.norm() > 0) {
      normal += d.normalized();
      ++n;
    }
  }
  if (n > 0 && normal.norm() > 0) p->normal = normal.normalized();
  const KeyFrame* ref = keyframe(p->reference_keyframe);
  if (ref == nullptr || p->observations.count(p->reference_keyframe) == 0) return;
  const std::size_t index = p->observations.at(p->reference_keyframe);
  const double distance = (p->position - ref->camera_center()).norm();
  const auto& f = ref->features;
  const int level = f.keys[index].level;
  const double level_scale = f.scales[static_cast<std::size_t>(level)];
  p->max_distance = distance * level_scale;
  p->min_distance = p->max_distance / f.scales.back();
}

void Map::sort_connections(KeyFrame& kf) {
  std::vector<std::pair<int, Id>> order;
  for (const auto& [id, w] : kf.connections) order.emplace_back(w, id);
  std::sort(order.begin(), order.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second < b.second;
  });
  kf.ordered_connections.clear();
  for (const auto& [w, id] : order) kf.ordered_connections.push_back(id);
}

void Map::erase_connection(Id keyframe, Id other) {
  KeyFrame* kf = this->keyframe(keyframe);
  if (kf == nullptr) return;
  if (kf->connections.erase(other) != 0) sort_connections(*kf);
}

void Map::update_connections(Id keyframe) {
  KeyFrame* kf = this->keyframe(keyframe);
  if (kf == nullptr || kf->bad) return;
  std::map<Id, int> counts;
  for (Id pid : kf->points) {
    const MapPoint* p = point(pid);
    if (p == nullptr) continue;
    for (const auto& [other, index] : p->observations) {
      if (other != keyframe) ++counts[other];
    }
  }
  std::map<Id, int> edges;
  Id strongest = kNone;
  int strongest_weight = 0;
  for (const auto& [other, w] : counts) {
    const KeyFrame* o = this->keyframe(other);
    if (o == nullptr || o->bad) continue;
    if (w > strongest_weight) {
      strongest_weight = w;
      strongest = other;
    }
    if (w >= kCovisibilityMin) edges[other] = w;
  }
  if (strongest == kNone) return;
  if (edges.empty()) edges[strongest] = strongest_weight;
  for (const auto& [other, w] : kf->connections) {
    if (edges.count(other) == 0) erase_connection(other, keyframe);
  }
  kf->connections = edges;
  sort_connections(*kf);
  for (const auto& [other, w] : edges) {
    KeyFrame* o = this->keyframe(other);
    o->connections[keyframe] = w;
    sort_connections(*o);
  }
  if (kf->parent == kNone && keyframe != keyframes_.begin()->first) {
    kf->parent = strongest;
    this->keyframe(strongest)->children.insert(keyframe);
  }
}

std::vector<Id> Map::best_covisibles(Id keyframe, std::size_t n) const {
  std::vector<Id> out;
  const KeyFrame* kf = this->keyframe(keyframe);
  if (kf == nullptr) return out;
  for (Id id : kf->ordered_connections) {
    const KeyFrame* o = this->keyframe(id);
    if (o == nullptr || o->bad) continue;
    out.push_back(id);
    if (n != 0 && out.size() >= n) break;
  }
  return out;
}

void Map::move_map(long from, long into, const Isometry& into_from_from) {
  const Isometry from_from_into = into_from_from.inverse();
  std::set<Id> moved;
  for (auto& [id, kf] : keyframes_) {
    if (kf.map_id != from) continue;
    moved.insert(id);
    kf.map_id = into;
    kf.cam_from_world = kf.cam_from_world * from_from_into;
    kf.bridges_gap = false;
    kf.anchors_map = false;
  }
  // The tracker's local map stays inside one map, so a point seen from a moved keyframe is seen
  // only from moved ones.
  for (auto& [id, mp] : points_) {
    const bool in_from = std::any_of(mp.observations.begin(), mp.observations.end(),
                                     [&](const auto& o) { return moved.count(o.first) != 0; });
    if (in_from) mp.position = into_from_from * mp.position;
  }
  bump_pose_epoch();
}

void Map::cull_keyframe(Id keyframe) {
  KeyFrame* kf = this->keyframe(keyframe);
  if (kf == nullptr || kf->bad || keyframe == keyframes_.begin()->first) return;
  database_.erase(keyframe);
  for (const auto& [other, w] : kf->connections) erase_connection(other, keyframe);
  kf->connections.clear();
  kf->ordered_connections.clear();
  const std::vector<Id> points = kf->points;
  for (Id pid : points) erase_observation(pid, keyframe);
  kf = this->keyframe(keyframe);

  // New parents for the children: repeatedly attach the child with the strongest covisibility
  // to a keyframe already in the tree (the culled one's parent or an already re-attached child).
  std::set<Id> candidates = {kf->parent};
  std::set<Id> children = kf->children;
  while (!children.empty()) {
    Id best_child = kNone;
    Id best_parent = kNone;
    int best_weight = -1;
    for (Id c : children) {
      const KeyFrame* child = this->keyframe(c);
      if (child == nullptr) continue;
      for (const auto& [other, w] : child->connections) {
        if (candidates.count(other) != 0 && w > best_weight) {
          best_weight = w;
          best_child = c;
          best_parent = other;
        }
      }
    }
    if (best_child == kNone) break;
    this->keyframe(best_child)->parent = best_parent;
    this->keyframe(best_parent)->children.insert(best_child);
    candidates.insert(best_child);
    children.erase(best_child);
  }
  for (Id c : children) {
    if (KeyFrame* child = this->keyframe(c); child != nullptr) {
      child->parent = kf->parent;
      if (KeyFrame* p = this->keyframe(kf->parent); p != nullptr) p->children.insert(c);
    }
  }
  if (KeyFrame* p = this->keyframe(kf->parent); p != nullptr) {
    p->children.erase(keyframe);
    kf->cam_from_parent = kf->cam_from_world * p->cam_from_world.inverse();
  }
  kf->children.clear();
  kf->bad = true;
}

Isometry Map::keyframe_pose(Id keyframe) const {
  Isometry relative = Isometry::Identity();
  const KeyFrame* kf = this->keyframe(keyframe);
  // Each hop reaches the keyframe that was good when the previous one was culled, so the chain
  // has no cycle and ends at a good keyframe.
  while (kf != nullptr && kf->bad) {
    relative = relative * kf->cam_from_parent;
    kf = this->keyframe(kf->parent);
  }
  return kf == nullptr ? relative : relative * kf->cam_from_world;
}

}  // namespace rdh::map
