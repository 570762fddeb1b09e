// The dense map's OctoMap (paper §3.2): a ColorOcTree built from coloured points, written as
// `.ot` (the full ColorOcTree, OctoMap's AbstractOcTree::write format) and as `.bt` (an OcTree
// with the same maximum-likelihood occupancy, OctoMap's binary format, what ROS octomap_server
// loads), and a reader that loads either file with OctoMap's own readers and summarises it.
//
// Model: each voxel holds OctoMap's clamped log-odds occupancy and an RGB colour.
// - Point insertion (the paper's): every point is a hit on its voxel (updateNode occupied), its
//   colour is blended in with ColorOcTree::integrateNodeColor; nothing is cleared.
// - Scan insertion: the points of one sensor position are ray-cast from that origin
//   (insertPointCloud), so the voxels along each ray are misses (free space is cleared, e.g.
//   where a person stood in an earlier keyframe) and the end voxels are hits; colours are
//   blended into the end voxels that are occupied afterwards.
// Insertion is lazy (no inner-node update, no pruning); inner nodes are brought up to date
// before any query of the whole tree or any write. Pruning keeps colours: eight sibling leaves
// are merged only when their occupancy and colour are identical (OctoMap's own ColorOcTree
// pruning ignores colour and would average it away).
//
// Errors: std::invalid_argument for bad arguments, std::runtime_error for I/O and file-format
// failures; messages name the path.
#pragma once

#include "rdh/dense/cloud_filters.h"

#include <array>
#include <cstdint>
#include <memory>
#include <string>

namespace octomap {
class ColorOcTree;
}

namespace rdh::dense {

/// What the map knows about one point of space.
enum class VoxelState : std::uint8_t { Unknown, Free, Occupied };

/// A summary of an octree: counts, resolution, the box of its occupied voxels.
struct OctreeStats {
  /// "ColorOcTree" or "OcTree".
  std::string tree_type;
  /// Edge of the finest voxels, metres.
  double resolution = 0.0;
  /// All nodes (inner and leaves).
  std::uint64_t nodes = 0;
  /// Leaves (a pruned leaf counts once).
  std::uint64_t leaves = 0;
  /// Leaves classified occupied.
  std::uint64_t occupied_leaves = 0;
  /// Leaves classified free.
  std::uint64_t free_leaves = 0;
  /// Finest-resolution voxels inside occupied leaves (independent of pruning).
  std::uint64_t occupied_voxels = 0;
  /// Finest-resolution voxels inside free leaves (independent of pruning).
  std::uint64_t free_voxels = 0;
  /// Occupied leaves whose colour is set (ColorOcTree only; OctoMap treats white as unset).
  std::uint64_t colored_leaves = 0;
  /// Mean colour of the coloured occupied leaves (0 when there are none).
  std::array<double, 3> mean_color{0.0, 0.0, 0.0};
  /// Whether any voxel is occupied; the box below is meaningful only then.
  bool has_occupied = false;
  /// Lower corner of the box around all occupied voxels, metres.
  std::array<double, 3> occupied_min{0.0, 0.0, 0.0};
  /// Upper corner of the box around all occupied voxels, metres.
  std::array<double, 3> occupied_max{0.0, 0.0, 0.0};
};

/// A ColorOcTree under construction.
class ColorOctomapBuilder {
 public:
  /// An empty map with voxels of `resolution` metres (finite, > 0; else std::invalid_argument).
  explicit ColorOctomapBuilder(double resolution);
  ~ColorOctomapBuilder();
  ColorOctomapBuilder(const ColorOctomapBuilder&) = delete;
  ColorOctomapBuilder& operator=(const ColorOctomapBuilder&) = delete;

  /// The paper's insertion: each point marks its voxel occupied and blends in its colour.
  /// All points are checked first (finite, inside the octree's range), so a rejected batch
  /// changes nothing.
  void insert_points(const ColorCloud& cloud);

  /// Ray-cast insertion of the points seen from `origin` (world frame, metres): free space
  /// along the rays, hits at the ends. `max_range` < 0 means unlimited; otherwise rays are
  /// cut at max_range metres (no hit is recorded for the cut ones) and it must be finite
  /// and > 0. The batch is checked first, as in insert_points.
  void insert_scan(const ColorCloud& cloud, const std::array<double, 3>& origin, double max_range);

  /// Occupancy at a point (Unknown outside the octree's range or for non-finite coordinates).
  VoxelState state_at(double x, double y, double z) const;

  /// The voxel edge in metres.
  double resolution() const;

  /// A summary of the map as it would be written.
  OctreeStats stats();

  /// Write the ColorOcTree (`.ot`) to `path`. Throws std::runtime_error naming the path.
  void write_ot(const std::string& path);

  /// Write an OcTree with the same maximum-likelihood occupancy in OctoMap's binary format
  /// (`.bt`) to `path`. Throws std::runtime_error naming the path.
  void write_bt(const std::string& path);

 private:
  void finish();
  void check_batch(const ColorCloud& cloud) const;

  std::unique_ptr<octomap::ColorOcTree> tree_;
  bool dirty_ = false;
};

/// Read a `.ot` (must hold a ColorOcTree) or `.bt` file with OctoMap's readers and summarise it.
/// The format is told by the file's first line, not its name. The file's node structure is
/// checked before OctoMap parses it: OctoMap itself returns a partial tree without any error for
/// a truncated file, and keeps reading uninitialised bytes past the end of corrupt data.
/// Throws std::runtime_error naming the path: cannot be opened, not an OctoMap file, truncated or
/// corrupt, a `.ot` that is not a ColorOcTree.
OctreeStats read_octree_stats(const std::string& path);

}  // namespace rdh::dense
