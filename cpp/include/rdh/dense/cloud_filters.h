// Point-cloud filters of the dense map (paper §3.2): statistical outlier removal, then a voxel
// grid. Both wrap PCL and add what PCL leaves out: argument checks that throw instead of
// printing a warning, and a voxel grid that stays correct when the cloud's extent is too large
// for PCL's 32-bit voxel indices (PCL would silently return the input unchanged).
//
// Errors: std::invalid_argument for bad arguments, std::runtime_error for failures.
#pragma once

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cstddef>

namespace rdh::dense {

/// The coloured cloud every dense-mapping stage passes on.
using ColorCloud = pcl::PointCloud<pcl::PointXYZRGB>;

/// Remove points whose mean distance to their `k` nearest neighbours exceeds
/// mean + stddev_mul * stddev of that distance over the whole cloud
/// (pcl::StatisticalOutlierRemoval).
///
/// Keeps the order of the surviving points. An empty cloud gives an empty cloud; a non-empty cloud
/// needs more than `k` points. Throws std::invalid_argument for a null cloud, k < 1, k too large
/// for PCL, a non-finite stddev_mul, a cloud of 1..=k points or a non-finite point.
ColorCloud statistical_outlier_filter(const ColorCloud::ConstPtr& cloud, std::size_t k,
                                      double stddev_mul);

/// Replace the points of each cubic voxel of edge `leaf` metres by their centroid with their mean
/// colour (pcl::VoxelGrid; voxels are aligned to integer multiples of `leaf`).
///
/// When the cloud spans more than 2^31 voxels, it is split along voxel boundaries into chunks
/// PCL can index, so the result is the same as with unbounded indices. Throws
/// std::invalid_argument for a null cloud, a non-finite or non-positive leaf, a non-finite point,
/// or a point whose voxel index does not fit in 32 bits.
ColorCloud voxel_filter(const ColorCloud::ConstPtr& cloud, double leaf);

}  // namespace rdh::dense
