#include "rdh/ffi/dense.h"

#include "rdh/dense/cloud_filters.h"
#include "rdh/dense/color_octomap.h"
#include "rdh/ffi/guard.h"
#include "rdhslam/src/ffi.rs.h"

#include <memory>
#include <stdexcept>
#include <string>

namespace rdh::ffi {
namespace {

using rdh::dense::ColorCloud;

// Flat interleaved buffers -> PCL cloud, checking the lengths.
ColorCloud::Ptr to_cloud(rust::Slice<const float> xyz, rust::Slice<const std::uint8_t> rgb) {
  if (xyz.size() % 3 != 0) {
    throw std::invalid_argument("xyz buffer length " + std::to_string(xyz.size()) +
                                " is not a multiple of 3");
  }
  if (rgb.size() % 3 != 0) {
    throw std::invalid_argument("rgb buffer length " + std::to_string(rgb.size()) +
                                " is not a multiple of 3");
  }
  const std::size_t n = xyz.size() / 3;
  if (rgb.size() / 3 != n) {
    throw std::invalid_argument("mismatched buffer lengths: xyz holds " + std::to_string(n) +
                                " points but rgb holds " + std::to_string(rgb.size() / 3) +
                                " colours");
  }
  auto cloud = std::make_shared<ColorCloud>();
  cloud->resize(n);
  const float* p = xyz.data();
  const std::uint8_t* c = rgb.data();
  for (std::size_t i = 0; i < n; ++i) {
    auto& q = (*cloud)[i];
    q.x = p[3 * i];
    q.y = p[3 * i + 1];
    q.z = p[3 * i + 2];
    q.r = c[3 * i];
    q.g = c[3 * i + 1];
    q.b = c[3 * i + 2];
  }
  cloud->width = static_cast<std::uint32_t>(n);
  cloud->height = 1;
  cloud->is_dense = true;
  return cloud;
}

CloudBuffers to_buffers(const ColorCloud& cloud) {
  CloudBuffers out;
  out.xyz.reserve(3 * cloud.size());
  out.rgb.reserve(3 * cloud.size());
  for (const auto& q : cloud) {
    out.xyz.push_back(q.x);
    out.xyz.push_back(q.y);
    out.xyz.push_back(q.z);
    out.rgb.push_back(q.r);
    out.rgb.push_back(q.g);
    out.rgb.push_back(q.b);
  }
  return out;
}

OctomapInfo to_info(const rdh::dense::OctreeStats& s) {
  OctomapInfo info;
  info.tree_type = rust::String(s.tree_type);
  info.resolution = s.resolution;
  info.nodes = s.nodes;
  info.leaves = s.leaves;
  info.occupied_leaves = s.occupied_leaves;
  info.free_leaves = s.free_leaves;
  info.occupied_voxels = s.occupied_voxels;
  info.free_voxels = s.free_voxels;
  info.colored_leaves = s.colored_leaves;
  info.mean_color = s.mean_color;
  info.has_occupied = s.has_occupied;
  info.occupied_min = s.occupied_min;
  info.occupied_max = s.occupied_max;
  return info;
}

std::string to_path(rust::Str path) { return std::string(path); }

}  // namespace

CloudBuffers statistical_outlier_filter(rust::Slice<const float> xyz,
                                        rust::Slice<const std::uint8_t> rgb, std::size_t k,
                                        double stddev_mul) {
  return guarded("statistical_outlier_filter", [&] {
    return to_buffers(rdh::dense::statistical_outlier_filter(to_cloud(xyz, rgb), k, stddev_mul));
  });
}

CloudBuffers voxel_filter(rust::Slice<const float> xyz, rust::Slice<const std::uint8_t> rgb,
                          double leaf) {
  return guarded("voxel_filter",
                 [&] { return to_buffers(rdh::dense::voxel_filter(to_cloud(xyz, rgb), leaf)); });
}

OctomapBuilder::OctomapBuilder(double resolution)
    : impl_(std::make_unique<rdh::dense::ColorOctomapBuilder>(resolution)) {}

OctomapBuilder::~OctomapBuilder() = default;

void OctomapBuilder::insert_points(rust::Slice<const float> xyz,
                                   rust::Slice<const std::uint8_t> rgb) {
  guarded("OctomapBuilder::insert_points", [&] { impl_->insert_points(*to_cloud(xyz, rgb)); });
}

void OctomapBuilder::insert_scan(rust::Slice<const float> xyz, rust::Slice<const std::uint8_t> rgb,
                                 Vec3 origin, double max_range) {
  guarded("OctomapBuilder::insert_scan", [&] {
    impl_->insert_scan(*to_cloud(xyz, rgb), {origin.x, origin.y, origin.z}, max_range);
  });
}

VoxelState OctomapBuilder::state_at(Vec3 point) const {
  switch (impl_->state_at(point.x, point.y, point.z)) {
    case rdh::dense::VoxelState::Free:
      return VoxelState::Free;
    case rdh::dense::VoxelState::Occupied:
      return VoxelState::Occupied;
    case rdh::dense::VoxelState::Unknown:
      break;
  }
  return VoxelState::Unknown;
}

double OctomapBuilder::resolution() const { return impl_->resolution(); }

OctomapInfo OctomapBuilder::info() {
  return guarded("OctomapBuilder::info", [&] { return to_info(impl_->stats()); });
}

void OctomapBuilder::write_ot(rust::Str path) {
  guarded("OctomapBuilder::write_ot", [&] { impl_->write_ot(to_path(path)); });
}

void OctomapBuilder::write_bt(rust::Str path) {
  guarded("OctomapBuilder::write_bt", [&] { impl_->write_bt(to_path(path)); });
}

std::unique_ptr<OctomapBuilder> new_octomap_builder(double resolution) {
  return guarded("new_octomap_builder",
                 [&] { return std::make_unique<OctomapBuilder>(resolution); });
}

OctomapInfo read_octomap_info(rust::Str path) {
  return guarded("read_octomap_info",
                 [&] { return to_info(rdh::dense::read_octree_stats(to_path(path))); });
}

}  // namespace rdh::ffi
