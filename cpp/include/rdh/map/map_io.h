// The sparse map as a file (`rdhslam run --save-map` / `--load-map`): a versioned binary format,
// every field little-endian whatever the host, so a map moves between machines.
//
// Layout (version 3):
//   header   magic "RDHSMAP\0" (8 bytes), u32 format version, u64 payload length
//   payload  camera    f64 fx fy cx cy, u32 width height, f64 bf min_depth max_depth
//            pyramid   u32 levels, f64 scale factor
//            vocabulary u64 word count, u64 hash (0 0 = the map was built without one)
//            i64 next keyframe id, i64 next point id
//            u64 keyframe count, then per keyframe (id order):
//              i64 id, i64 frame index, f64 timestamp, f64[12] T_c_w (3x4, row-major),
//              u8 bad, i64 map id, u8 bridges_gap, u8 anchors_map (map.h), i64 parent,
//              f64[12] T_c_parent, u64 children + i64 each,
//              u64 connections + (i64 keyframe, i32 weight) each,
//              u64 keypoints + per keypoint f32 x y, i32 level, f32 angle response size,
//                u8[32] descriptor, f64 depth, f64 u_right, u8 in the thermal camera's
//                unknown area, i64 map point (-1 = none)
//            u64 point count, then per point (id order):
//              i64 id, f64[3] position, u8[32] descriptor, f64[3] normal, f64 min/max distance,
//              i64 reference keyframe, i64 first keyframe, i32 visible found,
//              u8 unverified, i32 consistent inconsistent,
//              u64 observations + (i64 keyframe, u64 keypoint) each
//   trailer  u64 FNV-1a 64 hash of the payload
//
// Reading checks, in this order, and throws std::runtime_error naming the file and the problem:
// magic (a foreign file), version, the payload length against the file size (truncation), the
// checksum (corruption), then every read is bounds-checked and every count is checked against
// the bytes left, and every id a keyframe or point refers to must exist. A map is loaded only
// by a system with the same camera, pyramid and vocabulary it was built with. Bags of words are
// not stored: they are recomputed from the vocabulary; the search grids likewise.
#pragma once

#include "rdh/map/features.h"
#include "rdh/map/map.h"
#include "rdh/orb/types.h"
#include "rdh/place/vocabulary.h"

#include <cstdint>
#include <string>
#include <vector>

namespace rdh::map {

/// The format version this build writes and reads.
constexpr std::uint32_t kMapFormatVersion = 3;

/// What a map must agree with to be loaded (and what it records when saved).
struct MapContext {
  FeatureCamera camera;
  orb::OrbSettings orb;
  /// Null when the system runs without place recognition.
  const place::Vocabulary* vocabulary = nullptr;
};

/// A hash of a vocabulary's tree (structure, descriptors and weights), so a map refuses a
/// different vocabulary with the same word count.
std::uint64_t vocabulary_hash(const place::Vocabulary& vocabulary);

/// The file bytes of `map`.
std::vector<std::uint8_t> serialize_map(const Map& map, const MapContext& context);

/// Fill the empty `map` from file bytes; `name` (the file) is named in every error. Throws
/// std::runtime_error for a foreign, truncated, corrupt or mismatching file (the map is left
/// empty then), std::logic_error when `map` is not empty.
void deserialize_map(const std::uint8_t* data, std::size_t size, const std::string& name,
                     const MapContext& context, Map& map);

}  // namespace rdh::map
