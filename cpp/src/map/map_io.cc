// The map file format (layout in rdh/map/map_io.h). Writing goes through a little-endian byte
// writer; reading through a reader that checks every access against the bytes left, so no
// file, however damaged, makes the reader touch memory outside it or allocate more than the
// file could hold.
#include "rdh/map/map_io.h"

#include "rdh/place/bow.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <string>
#include <stdexcept>
#include <utility>

namespace rdh::map {
namespace {

constexpr char kMagic[8] = {'R', 'D', 'H', 'S', 'M', 'A', 'P', '\0'};
constexpr std::size_t kHeaderBytes = 8 + 4 + 8;
constexpr std::size_t kTrailerBytes = 8;
// Smallest encodings, for checking counts against the bytes left.
constexpr std::size_t kKeypointBytes = 4 * 2 + 4 + 4 * 3 + orb::kDescriptorBytes + 8 * 2 + 8 + 1;
constexpr std::size_t kKeyframeMinBytes = 8 * 3 + 8 * 12 + 1 + 8 + 8 * 12 + 8 * 3;
constexpr std::size_t kPointMinBytes =
    8 + 8 * 3 + orb::kDescriptorBytes + 8 * 3 + 8 * 2 + 8 * 2 + 4 * 2 + 1 + 4 * 2 + 8;

std::uint64_t fnv1a(const std::uint8_t* data, std::size_t size,
                    std::uint64_t hash = 0xcbf29ce484222325ULL) {
  for (std::size_t i = 0; i < size; ++i) {
    hash ^= data[i];
    hash *= 0x100000001b3ULL;
  }
  return hash;
}

std::uint64_t bits_of(double v) {
  std::uint64_t u = 0;
  std::memcpy(&u, &v, sizeof u);
  return u;
}

std::uint32_t bits_of(float v) {
  std::uint32_t u = 0;
  std::memcpy(&u, &v, sizeof u);
  return u;
}

/// Appends little-endian fields.
class Writer {
 public:
  void u8(std::uint8_t v) { out_.push_back(v); }
  void u32(std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out_.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void u64(std::uint64_t v) {
    for (int i = 0; i < 8; ++i) out_.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
  }
  void i32(std::int32_t v) { u32(static_cast<std::uint32_t>(v)); }
  void i64(std::int64_t v) { u64(static_cast<std::uint64_t>(v)); }
  void f32(float v) { u32(bits_of(v)); }
  void f64(double v) { u64(bits_of(v)); }
  void bytes(const std::uint8_t* p, std::size_t n) { out_.insert(out_.end(), p, p + n); }
  void count(std::size_t n) { u64(static_cast<std::uint64_t>(n)); }
  /// The top 3x4 of the matrix, row-major (the last row of an isometry is fixed).
  void isometry(const Isometry& t) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) f64(t.matrix()(r, c));
    }
  }
  std::vector<std::uint8_t>& data() { return out_; }

 private:
  std::vector<std::uint8_t> out_;
};

/// Reads little-endian fields; every read is checked against the end of the payload and a
/// failure names the file, what was being read and where.
class Reader {
 public:
  Reader(const std::uint8_t* data, std::size_t size, std::size_t file_offset, std::string where)
      : data_(data), size_(size), base_(file_offset), where_(std::move(where)) {}

  [[noreturn]] void fail(const std::string& problem) const {
    throw std::runtime_error(where_ + problem);
  }

  const std::uint8_t* take(std::size_t n, const char* what) {
    if (n > size_ - pos_) {
      fail("truncated or corrupt: " + std::string(what) + " needs " + std::to_string(n) +
           " bytes at offset " + std::to_string(base_ + pos_) + ", only " +
           std::to_string(size_ - pos_) + " left");
    }
    const std::uint8_t* p = data_ + pos_;
    pos_ += n;
    return p;
  }
  std::uint8_t u8(const char* what) { return *take(1, what); }
  std::uint32_t u32(const char* what) {
    const std::uint8_t* p = take(4, what);
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
    return v;
  }
  std::uint64_t u64(const char* what) {
    const std::uint8_t* p = take(8, what);
    std::uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
    return v;
  }
  std::int32_t i32(const char* what) { return static_cast<std::int32_t>(u32(what)); }
  std::int64_t i64(const char* what) { return static_cast<std::int64_t>(u64(what)); }
  float f32(const char* what) {
    const std::uint32_t u = u32(what);
    float v = 0.0F;
    std::memcpy(&v, &u, sizeof v);
    return v;
  }
  double f64(const char* what) {
    const std::uint64_t u = u64(what);
    double v = 0.0;
    std::memcpy(&v, &u, sizeof v);
    return v;
  }
  /// A count of items of at least `item_bytes` each, refused when they cannot fit in what is
  /// left (a corrupt count must not make the reader allocate or loop on it).
  std::size_t count(const char* what, std::size_t item_bytes) {
    const std::size_t at = base_ + pos_;
    const std::uint64_t n = u64(what);
    const std::size_t left = size_ - pos_;
    if (n > left / std::max<std::size_t>(item_bytes, 1)) {
      fail("corrupt count at offset " + std::to_string(at) + ": " + std::to_string(n) + " " + what +
           " cannot fit in the " + std::to_string(left) + " bytes left");
    }
    return static_cast<std::size_t>(n);
  }
  Isometry isometry(const char* what) {
    Isometry t = Isometry::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) {
        const double v = f64(what);
        if (!std::isfinite(v)) fail(std::string(what) + " is not finite");
        t.matrix()(r, c) = v;
      }
    }
    return t;
  }
  std::size_t left() const { return size_ - pos_; }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
  std::size_t base_;
  std::string where_;
};

void write_keyframe(Writer& w, const KeyFrame& kf) {
  w.i64(kf.id);
  w.i64(kf.frame_index);
  w.f64(kf.timestamp);
  w.isometry(kf.cam_from_world);
  w.u8(kf.bad ? 1 : 0);
  w.i64(kf.map_id);
  w.u8(kf.bridges_gap ? 1 : 0);
  w.u8(kf.anchors_map ? 1 : 0);
  w.i64(kf.parent);
  w.isometry(kf.cam_from_parent);
  w.count(kf.children.size());
  for (Id c : kf.children) w.i64(c);
  w.count(kf.connections.size());
  for (const auto& [other, weight] : kf.connections) {
    w.i64(other);
    w.i32(weight);
  }
  const FrameFeatures& f = kf.features;
  w.count(f.size());
  for (std::size_t i = 0; i < f.size(); ++i) {
    const orb::Keypoint& k = f.keys[i];
    w.f32(k.x);
    w.f32(k.y);
    w.i32(k.level);
    w.f32(k.angle);
    w.f32(k.response);
    w.f32(k.size);
    w.bytes(f.descriptor(i), orb::kDescriptorBytes);
    w.f64(f.depth[i]);
    w.f64(f.u_right[i]);
    w.u8(f.in_unknown(i) ? 1 : 0);
    w.i64(i < kf.points.size() ? kf.points[i] : kNone);
  }
}

void write_point(Writer& w, const MapPoint& p) {
  w.i64(p.id);
  for (int i = 0; i < 3; ++i) w.f64(p.position[i]);
  w.bytes(p.descriptor.data(), p.descriptor.size());
  for (int i = 0; i < 3; ++i) w.f64(p.normal[i]);
  w.f64(p.min_distance);
  w.f64(p.max_distance);
  w.i64(p.reference_keyframe);
  w.i64(p.first_keyframe);
  w.i32(p.visible);
  w.i32(p.found);
  w.u8(p.unverified ? 1 : 0);
  w.i32(p.consistent);
  w.i32(p.inconsistent);
  w.count(p.observations.size());
  for (const auto& [kf, index] : p.observations) {
    w.i64(kf);
    w.u64(static_cast<std::uint64_t>(index));
  }
}

std::string describe(const FeatureCamera& c) {
  return "fx " + std::to_string(c.fx) + " fy " + std::to_string(c.fy) + " cx " +
         std::to_string(c.cx) + " cy " + std::to_string(c.cy) + ", " + std::to_string(c.width) +
         "x" + std::to_string(c.height) + ", bf " + std::to_string(c.bf);
}

bool close(double a, double b) {
  return std::abs(a - b) <= 1e-9 * std::max({1.0, std::abs(a), std::abs(b)});
}

KeyFrame read_keyframe(Reader& r, const MapContext& context) {
  KeyFrame kf;
  kf.id = r.i64("keyframe id");
  kf.frame_index = r.i64("keyframe frame index");
  kf.timestamp = r.f64("keyframe timestamp");
  kf.cam_from_world = r.isometry("keyframe pose");
  kf.bad = r.u8("keyframe bad flag") != 0;
  kf.map_id = r.i64("keyframe map id");
  // A map's number is taken when its first keyframe is made, so it never exceeds that id.
  if (kf.map_id < 0 || kf.map_id > kf.id) {
    r.fail("keyframe " + std::to_string(kf.id) + " has map id " + std::to_string(kf.map_id) +
           ", outside 0..=" + std::to_string(kf.id));
  }
  kf.bridges_gap = r.u8("keyframe gap flag") != 0;
  kf.anchors_map = r.u8("keyframe anchor flag") != 0;
  kf.parent = r.i64("keyframe parent");
  kf.cam_from_parent = r.isometry("keyframe pose relative to its parent");
  const std::size_t n_children = r.count("children", 8);
  for (std::size_t i = 0; i < n_children; ++i) kf.children.insert(r.i64("child id"));
  const std::size_t n_connections = r.count("covisibility connections", 12);
  for (std::size_t i = 0; i < n_connections; ++i) {
    const Id other = r.i64("connected keyframe");
    kf.connections[other] = r.i32("connection weight");
  }
  const std::size_t n = r.count("keypoints", kKeypointBytes);
  orb::Features extracted;
  extracted.keypoints.resize(n);
  extracted.descriptors.resize(n * orb::kDescriptorBytes);
  std::vector<double> depth(n);
  std::vector<double> u_right(n);
  std::vector<bool> unknown(n);
  kf.points.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    orb::Keypoint& k = extracted.keypoints[i];
    k.x = r.f32("keypoint x");
    k.y = r.f32("keypoint y");
    k.level = r.i32("keypoint level");
    k.angle = r.f32("keypoint angle");
    k.response = r.f32("keypoint response");
    k.size = r.f32("keypoint size");
    if (!std::isfinite(k.x) || !std::isfinite(k.y) || k.level < 0 ||
        k.level >= context.orb.n_levels) {
      r.fail("keyframe " + std::to_string(kf.id) + " keypoint " + std::to_string(i) +
             " is corrupt (position not finite or pyramid level " + std::to_string(k.level) +
             " outside 0.." + std::to_string(context.orb.n_levels - 1) + ")");
    }
    std::memcpy(extracted.descriptors.data() + i * orb::kDescriptorBytes,
                r.take(orb::kDescriptorBytes, "descriptor"), orb::kDescriptorBytes);
    depth[i] = r.f64("keypoint depth");
    u_right[i] = r.f64("keypoint right coordinate");
    unknown[i] = r.u8("keypoint unknown flag") != 0;
    kf.points[i] = r.i64("keypoint map point");
  }
  // The grid and the pyramid tables are derived data; depth and u_R are restored as saved.
  kf.features =
      make_features(std::move(extracted), std::vector<float>(n, 0.0F), context.camera, context.orb);
  kf.features.depth = std::move(depth);
  kf.features.u_right = std::move(u_right);
  kf.features.unknown = std::move(unknown);
  return kf;
}

MapPoint read_point(Reader& r) {
  MapPoint p;
  p.id = r.i64("point id");
  for (int i = 0; i < 3; ++i) p.position[i] = r.f64("point position");
  if (!p.position.allFinite()) r.fail("point " + std::to_string(p.id) + " position not finite");
  std::memcpy(p.descriptor.data(), r.take(p.descriptor.size(), "point descriptor"),
              p.descriptor.size());
  for (int i = 0; i < 3; ++i) p.normal[i] = r.f64("point normal");
  p.min_distance = r.f64("point min distance");
  p.max_distance = r.f64("point max distance");
  p.reference_keyframe = r.i64("point reference keyframe");
  p.first_keyframe = r.i64("point first keyframe");
  p.visible = r.i32("point visible count");
  p.found = r.i32("point found count");
  p.unverified = r.u8("point unverified flag") != 0;
  p.consistent = r.i32("point consistent count");
  p.inconsistent = r.i32("point inconsistent count");
  const std::size_t n = r.count("observations", 16);
  for (std::size_t i = 0; i < n; ++i) {
    const Id kf = r.i64("observing keyframe");
    p.observations[kf] = static_cast<std::size_t>(r.u64("observing keypoint"));
  }
  return p;
}

/// Every id a keyframe or point refers to must exist, so the map never follows a dangling id.
void check_references(const Reader& r, const std::map<Id, KeyFrame>& keyframes,
                      const std::map<Id, MapPoint>& points) {
  const auto kf_ok = [&](Id id) { return id == kNone || keyframes.count(id) != 0; };
  for (const auto& [id, kf] : keyframes) {
    const std::string who = "keyframe " + std::to_string(id);
    if (!kf_ok(kf.parent) || kf.parent == id) r.fail(who + " has an unknown parent");
    for (Id c : kf.children) {
      if (c == kNone || !kf_ok(c)) r.fail(who + " has an unknown child " + std::to_string(c));
    }
    for (const auto& [other, w] : kf.connections) {
      if (other == kNone || other == id || !kf_ok(other)) {
        r.fail(who + " is connected to an unknown keyframe " + std::to_string(other));
      }
    }
    for (Id p : kf.points) {
      if (p != kNone && points.count(p) == 0) {
        r.fail(who + " refers to an unknown map point " + std::to_string(p));
      }
    }
    // A culled keyframe's pose follows parents to a good keyframe; no cycles. The parents on
    // the way may come later in id order, so their ids are checked here, not only in their
    // own turn.
    const KeyFrame* k = &kf;
    std::size_t hops = 0;
    while (k->bad) {
      const auto parent = keyframes.find(k->parent);
      if (parent == keyframes.end() || ++hops > keyframes.size()) {
        r.fail(who + " is culled but its parents never reach a kept keyframe");
      }
      k = &parent->second;
    }
  }
  for (const auto& [id, p] : points) {
    const std::string who = "map point " + std::to_string(id);
    if (!kf_ok(p.reference_keyframe) || !kf_ok(p.first_keyframe)) {
      r.fail(who + " has an unknown reference keyframe");
    }
    for (const auto& [kf, index] : p.observations) {
      auto it = keyframes.find(kf);
      if (it == keyframes.end() || index >= it->second.features.size()) {
        r.fail(who + " has an observation by unknown keyframe " + std::to_string(kf) +
               " keypoint " + std::to_string(index));
      }
    }
  }
}

}  // namespace

std::uint64_t vocabulary_hash(const place::Vocabulary& vocabulary) {
  Writer w;
  w.u32(static_cast<std::uint32_t>(vocabulary.branching()));
  w.u32(static_cast<std::uint32_t>(vocabulary.depth()));
  for (const auto& node : vocabulary.nodes()) {
    w.u32(node.parent);
    w.bytes(node.descriptor.data(), node.descriptor.size());
    w.f64(node.weight);
  }
  return fnv1a(w.data().data(), w.data().size());
}

std::vector<std::uint8_t> serialize_map(const Map& map, const MapContext& context) {
  Writer payload;
  const FeatureCamera& c = context.camera;
  payload.f64(c.fx);
  payload.f64(c.fy);
  payload.f64(c.cx);
  payload.f64(c.cy);
  payload.u32(static_cast<std::uint32_t>(c.width));
  payload.u32(static_cast<std::uint32_t>(c.height));
  payload.f64(c.bf);
  payload.f64(c.min_depth);
  payload.f64(c.max_depth);
  payload.u32(static_cast<std::uint32_t>(context.orb.n_levels));
  payload.f64(context.orb.scale_factor);
  payload.u64(context.vocabulary != nullptr ? context.vocabulary->size() : 0);
  payload.u64(context.vocabulary != nullptr ? vocabulary_hash(*context.vocabulary) : 0);
  Id next_keyframe = 0;
  Id next_point = 0;
  if (!map.keyframes().empty()) next_keyframe = map.keyframes().rbegin()->first + 1;
  if (!map.points().empty()) next_point = map.points().rbegin()->first + 1;
  payload.i64(std::max(next_keyframe, map.next_keyframe_id()));
  payload.i64(std::max(next_point, map.next_point_id()));
  payload.count(map.keyframes().size());
  for (const auto& [id, kf] : map.keyframes()) write_keyframe(payload, kf);
  payload.count(map.points().size());
  for (const auto& [id, p] : map.points()) write_point(payload, p);

  Writer file;
  file.bytes(reinterpret_cast<const std::uint8_t*>(kMagic), sizeof kMagic);
  file.u32(kMapFormatVersion);
  file.count(payload.data().size());
  file.bytes(payload.data().data(), payload.data().size());
  file.u64(fnv1a(payload.data().data(), payload.data().size()));
  return std::move(file.data());
}

void deserialize_map(const std::uint8_t* data, std::size_t size, const std::string& name,
                     const MapContext& context, Map& map) {
  if (!map.keyframes().empty() || !map.points().empty()) {
    throw std::logic_error("map file " + name + ": a map can only be loaded into an empty map");
  }
  const std::string where = "map file " + name + ": ";
  Reader header(data, size, 0, where);
  // A prefix of the magic is a truncated map file; anything else is not a map file at all.
  if (size > 0 && std::memcmp(data, kMagic, std::min(size, sizeof kMagic)) != 0) {
    header.fail("not an rdhslam map file (wrong magic bytes)");
  }
  if (size < kHeaderBytes) {
    header.fail("truncated: " + std::to_string(size) + " bytes, shorter than the " +
                std::to_string(kHeaderBytes) + "-byte header");
  }
  header.take(sizeof kMagic, "magic");
  const std::uint32_t version = header.u32("format version");
  if (version != kMapFormatVersion) {
    header.fail("format version " + std::to_string(version) + ", this build reads version " +
                std::to_string(kMapFormatVersion));
  }
  const std::uint64_t payload_size = header.u64("payload length");
  const std::size_t body = size - kHeaderBytes;
  if (payload_size > body || body - payload_size < kTrailerBytes) {
    header.fail("truncated: the header announces " + std::to_string(payload_size) +
                " payload bytes and an 8-byte checksum, the file has " + std::to_string(body) +
                " bytes after the header");
  }
  if (body - payload_size != kTrailerBytes) {
    header.fail(std::to_string(body - payload_size - kTrailerBytes) +
                " unexpected bytes after the checksum");
  }
  const std::uint8_t* payload = data + kHeaderBytes;
  Reader trailer(payload + payload_size, kTrailerBytes, kHeaderBytes + payload_size, where);
  if (trailer.u64("checksum") != fnv1a(payload, payload_size)) {
    header.fail("checksum mismatch: the file is corrupt");
  }

  Reader r(payload, payload_size, kHeaderBytes, where);
  FeatureCamera saved;
  saved.fx = r.f64("camera fx");
  saved.fy = r.f64("camera fy");
  saved.cx = r.f64("camera cx");
  saved.cy = r.f64("camera cy");
  saved.width = static_cast<int>(r.u32("image width"));
  saved.height = static_cast<int>(r.u32("image height"));
  saved.bf = r.f64("camera bf");
  saved.min_depth = r.f64("min depth");
  saved.max_depth = r.f64("max depth");
  const FeatureCamera& c = context.camera;
  if (!close(saved.fx, c.fx) || !close(saved.fy, c.fy) || !close(saved.cx, c.cx) ||
      !close(saved.cy, c.cy) || saved.width != c.width || saved.height != c.height ||
      !close(saved.bf, c.bf)) {
    r.fail("the map was built with another camera (" + describe(saved) + "); this run's is " +
           describe(c));
  }
  const std::uint32_t levels = r.u32("pyramid levels");
  const double scale_factor = r.f64("pyramid scale factor");
  if (levels != static_cast<std::uint32_t>(context.orb.n_levels) ||
      !close(scale_factor, context.orb.scale_factor)) {
    r.fail("the map was built with an ORB pyramid of " + std::to_string(levels) + " levels x " +
           std::to_string(scale_factor) + "; this run's has " +
           std::to_string(context.orb.n_levels) + " x " + std::to_string(context.orb.scale_factor));
  }
  const std::uint64_t words = r.u64("vocabulary word count");
  const std::uint64_t hash = r.u64("vocabulary hash");
  const std::uint64_t run_words = context.vocabulary != nullptr ? context.vocabulary->size() : 0;
  const std::uint64_t run_hash =
      context.vocabulary != nullptr ? vocabulary_hash(*context.vocabulary) : 0;
  if (words != run_words || hash != run_hash) {
    r.fail("the map was built with a vocabulary of " + std::to_string(words) + " words (hash " +
           std::to_string(hash) + "); this run's has " + std::to_string(run_words) +
           " words (hash " + std::to_string(run_hash) +
           "): load it with the vocabulary (Vocabulary.file) it was built with");
  }
  const Id next_keyframe = r.i64("next keyframe id");
  const Id next_point = r.i64("next point id");

  std::map<Id, KeyFrame> keyframes;
  const std::size_t n_keyframes = r.count("keyframes", kKeyframeMinBytes);
  for (std::size_t i = 0; i < n_keyframes; ++i) {
    KeyFrame kf = read_keyframe(r, context);
    const Id id = kf.id;
    if (id < 0 || id >= next_keyframe || (!keyframes.empty() && id <= keyframes.rbegin()->first)) {
      r.fail("keyframe id " + std::to_string(id) + " out of order or out of range");
    }
    keyframes.emplace_hint(keyframes.end(), id, std::move(kf));
  }
  std::map<Id, MapPoint> points;
  const std::size_t n_points = r.count("map points", kPointMinBytes);
  for (std::size_t i = 0; i < n_points; ++i) {
    MapPoint p = read_point(r);
    const Id id = p.id;
    if (id < 0 || id >= next_point || (!points.empty() && id <= points.rbegin()->first)) {
      r.fail("map point id " + std::to_string(id) + " out of order or out of range");
    }
    points.emplace_hint(points.end(), id, std::move(p));
  }
  if (r.left() != 0) r.fail(std::to_string(r.left()) + " unread bytes after the map points");
  check_references(r, keyframes, points);

  // Bags of words come from the vocabulary, as when the keyframes were made (culled keyframes
  // are out of the place-recognition index and need none).
  if (context.vocabulary != nullptr) {
    const int level = place::direct_index_level(*context.vocabulary);
    for (auto& [id, kf] : keyframes) {
      if (kf.bad) continue;
      context.vocabulary->transform(kf.features.descriptors.data(), kf.features.size(), level,
                                    kf.bow, kf.bow_features);
    }
  }
  map.restore(std::move(keyframes), std::move(points), next_keyframe, next_point);
}

void Map::restore(std::map<Id, KeyFrame> keyframes, std::map<Id, MapPoint> points, Id next_keyframe,
                  Id next_point) {
  if (!keyframes_.empty() || !points_.empty()) {
    throw std::logic_error("Map::restore: the map is not empty");
  }
  keyframes_ = std::move(keyframes);
  points_ = std::move(points);
  next_keyframe_ = next_keyframe;
  next_point_ = next_point;
  database_.clear();
  for (auto& [id, kf] : keyframes_) {
    sort_connections(kf);
    if (!kf.bad && !kf.bow.empty()) database_.add(id, kf.bow);
  }
}

}  // namespace rdh::map
