//! The dense map's coloured point cloud and its PCL filters (paper §3.2): a statistical outlier
//! filter ([`statistical_outlier_filter`], the paper's k = 50, 1.0 sigma) and a voxel filter
//! ([`voxel_filter`], 1.5 cm). Points are in metres in whatever frame the caller uses (the world
//! frame for the map); colours are 8-bit RGB.

use crate::ffi;
use crate::slam::SlamError;

/// A coloured point cloud: `xyz[i]` (metres) has colour `rgb[i]`.
///
/// The two vectors must have the same length; functions taking a cloud return
/// [`SlamError::Backend`] ("mismatched buffer lengths ...") otherwise.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ColoredCloud {
    /// Point positions, metres.
    pub xyz: Vec<[f32; 3]>,
    /// Point colours, 8-bit RGB.
    pub rgb: Vec<[u8; 3]>,
}

impl ColoredCloud {
    /// An empty cloud.
    pub fn new() -> Self {
        Self::default()
    }

    /// An empty cloud with room for `n` points.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            xyz: Vec::with_capacity(n),
            rgb: Vec::with_capacity(n),
        }
    }

    /// Append one point with its colour.
    pub fn push(&mut self, xyz: [f32; 3], rgb: [u8; 3]) {
        self.xyz.push(xyz);
        self.rgb.push(rgb);
    }

    /// Number of points (the length of `xyz`).
    pub fn len(&self) -> usize {
        self.xyz.len()
    }

    /// Whether the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.xyz.is_empty()
    }

    pub(crate) fn from_buffers(buffers: ffi::CloudBuffers) -> Self {
        Self {
            xyz: buffers
                .xyz
                .chunks_exact(3)
                .map(|p| [p[0], p[1], p[2]])
                .collect(),
            rgb: buffers
                .rgb
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
        }
    }
}

/// Remove statistical outliers: a point goes when the mean distance to its `k` nearest
/// neighbours exceeds mean + `stddev_mul` x standard deviation of that distance over the cloud
/// (PCL `StatisticalOutlierRemoval`). Survivors keep their order.
///
/// An empty cloud gives an empty cloud; otherwise the cloud needs more than `k` points. Errors:
/// `k` = 0, non-finite `stddev_mul`, too few points, non-finite points, mismatched lengths.
pub fn statistical_outlier_filter(
    cloud: &ColoredCloud,
    k: usize,
    stddev_mul: f64,
) -> Result<ColoredCloud, SlamError> {
    let out = ffi::statistical_outlier_filter(
        cloud.xyz.as_flattened(),
        cloud.rgb.as_flattened(),
        k,
        stddev_mul,
    )?;
    Ok(ColoredCloud::from_buffers(out))
}

/// Downsample to one point per cubic voxel of edge `leaf` metres: the centroid of the voxel's
/// points with their mean colour (PCL `VoxelGrid`; voxels are aligned to multiples of `leaf`).
///
/// Clouds spanning more voxels than PCL's 32-bit indices can address are split into chunks
/// along voxel boundaries, with the same result. Errors: `leaf` not finite and > 0, non-finite
/// points, points too far out for 32-bit voxel indices, mismatched lengths.
pub fn voxel_filter(cloud: &ColoredCloud, leaf: f64) -> Result<ColoredCloud, SlamError> {
    let out = ffi::voxel_filter(cloud.xyz.as_flattened(), cloud.rgb.as_flattened(), leaf)?;
    Ok(ColoredCloud::from_buffers(out))
}
