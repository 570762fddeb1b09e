#include "rdh/dense/cloud_filters.h"

#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/filters/voxel_grid.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace rdh::dense {
namespace {

constexpr std::int64_t kMaxPclIndex = std::numeric_limits<std::int32_t>::max();

void check_finite_points(const ColorCloud& cloud) {
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const auto& p = cloud[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
      std::ostringstream msg;
      msg << "point " << i << " is not finite (" << p.x << ", " << p.y << ", " << p.z << ")";
      throw std::invalid_argument(msg.str());
    }
  }
}

ColorCloud empty_like(const ColorCloud& cloud) {
  ColorCloud out;
  out.header = cloud.header;
  out.width = 0;
  out.height = 1;
  out.is_dense = true;
  return out;
}

// The voxel index of one coordinate exactly as pcl::VoxelGrid computes it (float arithmetic).
float pcl_cell(float coordinate, float inverse_leaf) {
  return std::floor(coordinate * inverse_leaf);
}

// Voxel-index bounds of a subset of the cloud, plus PCL's own overflow estimate for it.
struct CellBounds {
  std::array<std::int64_t, 3> lo{};
  std::array<std::int64_t, 3> hi{};
  std::array<std::int64_t, 3> pcl_extent{};  // PCL's dx, dy, dz from the float extent

  bool fits_pcl() const {
    std::int64_t cells = 1;
    std::int64_t pcl_cells = 1;
    for (std::size_t a = 0; a < 3; ++a) {
      cells *= hi[a] - lo[a] + 1;
      pcl_cells *= pcl_extent[a];
      // Bail out early so the products never overflow 64 bits.
      if (cells > kMaxPclIndex || pcl_cells > kMaxPclIndex) return false;
    }
    return true;
  }
};

CellBounds bounds_of(const ColorCloud& cloud, const pcl::Indices& indices, float inverse_leaf) {
  std::array<float, 3> min_p{std::numeric_limits<float>::max(), std::numeric_limits<float>::max(),
                             std::numeric_limits<float>::max()};
  std::array<float, 3> max_p{std::numeric_limits<float>::lowest(),
                             std::numeric_limits<float>::lowest(),
                             std::numeric_limits<float>::lowest()};
  for (const auto index : indices) {
    const auto& p = cloud[static_cast<std::size_t>(index)];
    const std::array<float, 3> xyz{p.x, p.y, p.z};
    for (std::size_t a = 0; a < 3; ++a) {
      min_p[a] = std::min(min_p[a], xyz[a]);
      max_p[a] = std::max(max_p[a], xyz[a]);
    }
  }
  CellBounds b;
  for (std::size_t a = 0; a < 3; ++a) {
    b.lo[a] = static_cast<std::int64_t>(pcl_cell(min_p[a], inverse_leaf));
    b.hi[a] = static_cast<std::int64_t>(pcl_cell(max_p[a], inverse_leaf));
    const float extent = (max_p[a] - min_p[a]) * inverse_leaf;
    b.pcl_extent[a] = static_cast<std::int64_t>(extent) + 1;
  }
  return b;
}

void run_voxel_grid(const ColorCloud::ConstPtr& cloud, pcl::IndicesPtr indices, float leaf,
                    ColorCloud& out) {
  pcl::VoxelGrid<pcl::PointXYZRGB> grid;
  grid.setInputCloud(cloud);
  grid.setIndices(std::move(indices));
  grid.setLeafSize(leaf, leaf, leaf);
  grid.setDownsampleAllData(true);
  ColorCloud part;
  grid.filter(part);
  out += part;
}

// Split `indices` along voxel boundaries until every chunk fits PCL's 32-bit voxel indices.
void voxel_filter_chunked(const ColorCloud::ConstPtr& cloud, pcl::IndicesPtr indices, float leaf,
                          float inverse_leaf, ColorCloud& out) {
  if (indices->empty()) return;
  const CellBounds b = bounds_of(*cloud, *indices, inverse_leaf);
  if (b.fits_pcl()) {
    run_voxel_grid(cloud, std::move(indices), leaf, out);
    return;
  }
  std::size_t axis = 0;
  for (std::size_t a = 1; a < 3; ++a) {
    if (b.hi[a] - b.lo[a] > b.hi[axis] - b.lo[axis]) axis = a;
  }
  const std::int64_t mid = b.lo[axis] + (b.hi[axis] - b.lo[axis]) / 2;
  auto low = std::make_shared<pcl::Indices>();
  auto high = std::make_shared<pcl::Indices>();
  for (const auto index : *indices) {
    const auto& p = (*cloud)[static_cast<std::size_t>(index)];
    const float c = axis == 0 ? p.x : (axis == 1 ? p.y : p.z);
    if (static_cast<std::int64_t>(pcl_cell(c, inverse_leaf)) <= mid) {
      low->push_back(index);
    } else {
      high->push_back(index);
    }
  }
  indices.reset();
  voxel_filter_chunked(cloud, std::move(low), leaf, inverse_leaf, out);
  voxel_filter_chunked(cloud, std::move(high), leaf, inverse_leaf, out);
}

}  // namespace

ColorCloud statistical_outlier_filter(const ColorCloud::ConstPtr& cloud, std::size_t k,
                                      double stddev_mul) {
  if (!cloud) throw std::invalid_argument("statistical outlier filter: no input cloud");
  if (k < 1)
    throw std::invalid_argument("statistical outlier filter: k must be at least 1 (got 0)");
  // PCL searches k + 1 neighbours in an int.
  if (k >= static_cast<std::size_t>(std::numeric_limits<int>::max())) {
    throw std::invalid_argument("statistical outlier filter: k = " + std::to_string(k) +
                                " is too large");
  }
  if (!std::isfinite(stddev_mul)) {
    throw std::invalid_argument(
        "statistical outlier filter: stddev multiplier must be finite (got " +
        std::to_string(stddev_mul) + ")");
  }
  if (cloud->empty()) return empty_like(*cloud);
  if (cloud->size() <= k) {
    // PCL reads past its neighbour arrays when fewer than k + 1 points exist.
    throw std::invalid_argument(
        "statistical outlier filter: needs more than k = " + std::to_string(k) + " points, got " +
        std::to_string(cloud->size()));
  }
  check_finite_points(*cloud);

  pcl::StatisticalOutlierRemoval<pcl::PointXYZRGB> filter;
  filter.setInputCloud(cloud);
  filter.setMeanK(static_cast<int>(k));
  filter.setStddevMulThresh(stddev_mul);
  ColorCloud out;
  filter.filter(out);
  return out;
}

ColorCloud voxel_filter(const ColorCloud::ConstPtr& cloud, double leaf) {
  if (!cloud) throw std::invalid_argument("voxel filter: no input cloud");
  if (!std::isfinite(leaf) || leaf <= 0.0) {
    std::ostringstream msg;
    msg << "voxel filter: leaf size must be finite and > 0 (got " << leaf << ")";
    throw std::invalid_argument(msg.str());
  }
  const auto leaf_f = static_cast<float>(leaf);
  if (!(leaf_f > 0.0f) || !std::isfinite(leaf_f)) {
    std::ostringstream msg;
    msg << "voxel filter: leaf size " << leaf << " is not representable as a positive float";
    throw std::invalid_argument(msg.str());
  }
  if (cloud->empty()) return empty_like(*cloud);
  check_finite_points(*cloud);

  // PCL computes voxel indices as int from float(coordinate * (1 / leaf)).
  const float inverse_leaf = 1.0f / leaf_f;
  const auto limit = static_cast<float>(std::numeric_limits<std::int32_t>::max() / 2);
  for (std::size_t i = 0; i < cloud->size(); ++i) {
    const auto& p = (*cloud)[i];
    for (const float c : {p.x, p.y, p.z}) {
      if (!(std::fabs(pcl_cell(c, inverse_leaf)) < limit)) {
        std::ostringstream msg;
        msg << "voxel filter: point " << i << " (" << p.x << ", " << p.y << ", " << p.z
            << ") is too far from the origin for leaf size " << leaf
            << " (its voxel index does not fit in 32 bits)";
        throw std::invalid_argument(msg.str());
      }
    }
  }

  auto all = std::make_shared<pcl::Indices>(cloud->size());
  for (std::size_t i = 0; i < cloud->size(); ++i) (*all)[i] = static_cast<pcl::index_t>(i);
  ColorCloud out = empty_like(*cloud);
  voxel_filter_chunked(cloud, std::move(all), leaf_f, inverse_leaf, out);
  out.width = static_cast<std::uint32_t>(out.size());
  out.height = 1;
  out.is_dense = true;
  return out;
}

}  // namespace rdh::dense
