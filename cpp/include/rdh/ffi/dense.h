// Bridge adapter of the dense-mapping module: converts the flat buffers the Rust side passes
// (xyz interleaved f32 metres, rgb interleaved u8) into PCL clouds, calls rdh::dense, and turns
// the results into the shared structs declared in src/ffi.rs. Included by the cxx-generated
// code; the shared structs are defined there, so they are only declared here.
#pragma once

#include "rust/cxx.h"

#include <cstddef>
#include <cstdint>
#include <memory>

namespace rdh::dense {
class ColorOctomapBuilder;
}

namespace rdh::ffi {

struct CloudBuffers;
struct OctomapInfo;
struct Vec3;
enum class VoxelState : std::uint8_t;

/// pcl::StatisticalOutlierRemoval over the cloud (see rdh::dense::statistical_outlier_filter).
CloudBuffers statistical_outlier_filter(rust::Slice<const float> xyz,
                                        rust::Slice<const std::uint8_t> rgb, std::size_t k,
                                        double stddev_mul);

/// pcl::VoxelGrid with overflow-safe chunking (see rdh::dense::voxel_filter).
CloudBuffers voxel_filter(rust::Slice<const float> xyz, rust::Slice<const std::uint8_t> rgb,
                          double leaf);

/// The opaque ColorOcTree builder behind a UniquePtr on the Rust side.
class OctomapBuilder {
 public:
  explicit OctomapBuilder(double resolution);
  ~OctomapBuilder();
  OctomapBuilder(const OctomapBuilder&) = delete;
  OctomapBuilder& operator=(const OctomapBuilder&) = delete;

  void insert_points(rust::Slice<const float> xyz, rust::Slice<const std::uint8_t> rgb);
  void insert_scan(rust::Slice<const float> xyz, rust::Slice<const std::uint8_t> rgb, Vec3 origin,
                   double max_range);
  VoxelState state_at(Vec3 point) const;
  double resolution() const;
  OctomapInfo info();
  void write_ot(rust::Str path);
  void write_bt(rust::Str path);

 private:
  std::unique_ptr<rdh::dense::ColorOctomapBuilder> impl_;
};

/// A new, empty builder with voxels of `resolution` metres.
std::unique_ptr<OctomapBuilder> new_octomap_builder(double resolution);

/// Read a `.ot` or `.bt` file with OctoMap and summarise it.
OctomapInfo read_octomap_info(rust::Str path);

}  // namespace rdh::ffi
