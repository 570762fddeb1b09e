//! Safe Rust face of the C++ backend, and the only user of the bridge in [`crate::ffi`].
//!
//! Tracking features: ORB extraction with a static mask and brute-force matching
//! ([`extract_orb`], [`match_descriptors`]); pose-only optimisation on Ceres
//! ([`optimize_pose`]); a frame-to-frame RGB-D visual odometry built from both
//! ([`RgbdOdometry`]).
//! Bundle adjustment of poses and points with outlier rounds ([`bundle_adjust`]).
//!
//! Dense mapping (paper §3.2): the stitched keyframe cloud goes through a statistical outlier
//! filter ([`statistical_outlier_filter`], the paper's k = 50, 1.0 sigma) and a voxel filter
//! ([`voxel_filter`], 1.5 cm), then into an OctoMap ColorOcTree ([`OctomapBuilder`], 1.5 cm),
//! written as `map.ot` (ColorOcTree) and `map.bt` (binary OcTree for ROS `octomap_server`).
//!
//! Points are in metres in whatever frame the caller uses (the world frame for the map); colours
//! are 8-bit RGB. Every fallible call returns [`SlamError`] with the C++ exception's message.
//! Files are written atomically: C++ writes a temporary sibling, Rust syncs it and renames it onto
//! the final name, so an interrupted run never leaves a half-written map.

mod ba;
mod map_file;
mod odometry;
mod orb;
mod place_database;
mod pose;
mod system;
mod triangulation;
mod vocabulary;

pub use ba::{
    bundle_adjust, check_ba_jacobian, BaJacobianCheck, BaObservation, BaPose, BaResult, BaSettings,
};
pub use odometry::{OdometrySettings, OdometryStep, RgbdOdometry};
pub use orb::{
    extract_orb, hamming, match_descriptors, DescriptorMatch, MatchOptions, OrbFeatures,
    OrbKeypoint, OrbSettings, DESCRIPTOR_BYTES,
};
pub use place_database::{KeyframeDatabase, PlaceCandidate};
pub use pose::{
    check_reprojection_jacobian, optimize_pose, JacobianCheck, Pinhole, PoseEstimate,
    PoseObservation, PoseOptimSettings,
};
pub use system::{
    FrameStats, LocalBaRecord, MapPoint, MappingStats, SlamSettings, SlamSystem, TrackedKeypoint,
    TrackingMethod, TrackingState, DEFAULT_BASELINE_M, DEFAULT_TH_DEPTH,
};
// Loop closing.
pub use system::{
    check_pose_graph_jacobian, fit_loop_transform, LoopClosingSettings, LoopCounters, LoopEvent,
    LoopTransform, PoseGraphJacobianCheck,
};
pub use triangulation::{
    triangulate_keyframe_pair, NewPoint, PairTriangulation, TriangulationKeyframe,
};
pub use vocabulary::{BowVector, TrainOptions, Vocabulary, VocabularyInfo};

use crate::ffi;
use rdh_core::atomic::{commit_temporary, temporary_sibling};
use rdh_core::CoreError;
use std::path::{Path, PathBuf};

/// Everything that can go wrong in the C++ backend or around it.
#[derive(Debug, thiserror::Error)]
pub enum SlamError {
    /// The C++ backend rejected the arguments or failed; the C++ exception's message.
    #[error("{0}")]
    Backend(String),
    /// An argument the Rust side rejects before calling C++.
    #[error("{0}")]
    InvalidArgument(String),
    /// C++ could not write an output file.
    #[error("cannot write {}: {message}", path.display())]
    Write {
        /// The file that was to be written.
        path: PathBuf,
        /// The C++ message (it names the temporary file actually opened).
        message: String,
    },
    /// Syncing or renaming a finished output file failed.
    #[error(transparent)]
    Output(#[from] CoreError),
    /// A path the C++ side cannot take (it takes UTF-8 paths).
    #[error("path is not valid UTF-8: {}", .0.display())]
    NonUtf8Path(PathBuf),
}

impl From<cxx::Exception> for SlamError {
    fn from(e: cxx::Exception) -> Self {
        SlamError::Backend(e.what().to_owned())
    }
}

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

    fn from_buffers(buffers: ffi::CloudBuffers) -> Self {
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

/// What a map knows about a point of space.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VoxelState {
    /// Never observed, or outside the octree's range.
    Unknown,
    /// Observed free.
    Free,
    /// Observed occupied.
    Occupied,
}

/// An axis-aligned box, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Lower corner.
    pub min: [f64; 3],
    /// Upper corner.
    pub max: [f64; 3],
}

/// Summary of an octree, in memory ([`OctomapBuilder::info`]) or in a file
/// ([`read_octomap_info`]).
#[derive(Clone, Debug, PartialEq)]
pub struct OctomapInfo {
    /// `"ColorOcTree"` (a `.ot` file or a builder) or `"OcTree"` (a `.bt` file).
    pub tree_type: String,
    /// Finest voxel edge, metres.
    pub resolution: f64,
    /// All nodes, inner and leaves.
    pub nodes: u64,
    /// Leaves; a pruned leaf (eight equal siblings merged) counts once.
    pub leaves: u64,
    /// Leaves classified occupied.
    pub occupied_leaves: u64,
    /// Leaves classified free.
    pub free_leaves: u64,
    /// Finest-resolution voxels inside occupied leaves (does not depend on pruning).
    pub occupied_voxels: u64,
    /// Finest-resolution voxels inside free leaves (does not depend on pruning).
    pub free_voxels: u64,
    /// Occupied leaves with a colour (OctoMap treats pure white as "no colour"; 0 for `OcTree`).
    pub colored_leaves: u64,
    /// Mean colour of the coloured occupied leaves, `None` when there are none.
    pub mean_color: Option<[f64; 3]>,
    /// Box around all occupied voxels (voxel faces, not centres), `None` when none is occupied.
    pub occupied_bounds: Option<Aabb>,
}

impl From<ffi::OctomapInfo> for OctomapInfo {
    fn from(i: ffi::OctomapInfo) -> Self {
        Self {
            tree_type: i.tree_type,
            resolution: i.resolution,
            nodes: i.nodes,
            leaves: i.leaves,
            occupied_leaves: i.occupied_leaves,
            free_leaves: i.free_leaves,
            occupied_voxels: i.occupied_voxels,
            free_voxels: i.free_voxels,
            colored_leaves: i.colored_leaves,
            mean_color: (i.colored_leaves > 0).then_some(i.mean_color),
            occupied_bounds: i.has_occupied.then_some(Aabb {
                min: i.occupied_min,
                max: i.occupied_max,
            }),
        }
    }
}

/// An OctoMap ColorOcTree under construction (the dense map).
///
/// Two ways in: [`insert_points`](Self::insert_points), the paper's (each point a hit on its
/// voxel, colour blended in, no free space), and [`insert_scan`](Self::insert_scan), ray casting
/// from the sensor origin of one keyframe (free space along the rays is cleared, so voxels left
/// by a person walking away become free again). Colours are blended with OctoMap's
/// `integrateNodeColor`.
pub struct OctomapBuilder {
    /// Never null: set from a successful `new_octomap_builder`.
    inner: cxx::UniquePtr<ffi::OctomapBuilder>,
}

impl std::fmt::Debug for OctomapBuilder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OctomapBuilder")
            .field("resolution", &self.resolution())
            .finish_non_exhaustive()
    }
}

impl OctomapBuilder {
    /// An empty map with voxels of `resolution` metres (finite and > 0).
    pub fn new(resolution: f64) -> Result<Self, SlamError> {
        let inner = ffi::new_octomap_builder(resolution)?;
        if inner.is_null() {
            return Err(SlamError::Backend(
                "new_octomap_builder returned no builder".to_owned(),
            ));
        }
        Ok(Self { inner })
    }

    /// Voxel edge, metres.
    pub fn resolution(&self) -> f64 {
        self.inner.resolution()
    }

    /// Insert points as hits with their colours (the paper's insertion; no ray casting).
    ///
    /// The batch is checked first (finite points inside the octree's range, equal lengths),
    /// so a rejected batch changes nothing.
    pub fn insert_points(&mut self, cloud: &ColoredCloud) -> Result<(), SlamError> {
        self.inner
            .pin_mut()
            .insert_points(cloud.xyz.as_flattened(), cloud.rgb.as_flattened())?;
        Ok(())
    }

    /// Insert the points seen from `origin` (same frame, metres) by ray casting: voxels along
    /// each ray become freer, the end voxels more occupied and coloured. With `max_range`, rays
    /// longer than that are cut there and record no hit.
    ///
    /// Errors: non-finite or out-of-range origin or points, `max_range` not finite and > 0,
    /// mismatched lengths.
    pub fn insert_scan(
        &mut self,
        cloud: &ColoredCloud,
        origin: [f64; 3],
        max_range: Option<f64>,
    ) -> Result<(), SlamError> {
        let max_range = match max_range {
            None => -1.0,
            Some(r) if r.is_finite() && r > 0.0 => r,
            Some(r) => {
                return Err(SlamError::InvalidArgument(format!(
                    "max range must be finite and > 0 metres (got {r})"
                )))
            }
        };
        let [x, y, z] = origin;
        self.inner.pin_mut().insert_scan(
            cloud.xyz.as_flattened(),
            cloud.rgb.as_flattened(),
            ffi::Vec3 { x, y, z },
            max_range,
        )?;
        Ok(())
    }

    /// Occupancy at a point.
    pub fn state_at(&self, point: [f64; 3]) -> VoxelState {
        let [x, y, z] = point;
        match self.inner.state_at(ffi::Vec3 { x, y, z }) {
            ffi::VoxelState::Free => VoxelState::Free,
            ffi::VoxelState::Occupied => VoxelState::Occupied,
            _ => VoxelState::Unknown,
        }
    }

    /// Summary of the map as it would be written now.
    pub fn info(&mut self) -> Result<OctomapInfo, SlamError> {
        Ok(self.inner.pin_mut().info()?.into())
    }

    /// Write the ColorOcTree to `path` (OctoMap `.ot`), atomically.
    pub fn write_ot(&mut self, path: &Path) -> Result<(), SlamError> {
        let inner = &mut self.inner;
        write_atomically(path, |tmp| inner.pin_mut().write_ot(tmp))
    }

    /// Write the maximum-likelihood occupancy as a binary OcTree to `path` (OctoMap `.bt`, what
    /// ROS `octomap_server` loads), atomically.
    pub fn write_bt(&mut self, path: &Path) -> Result<(), SlamError> {
        let inner = &mut self.inner;
        write_atomically(path, |tmp| inner.pin_mut().write_bt(tmp))
    }
}

/// Read a `.ot` (must hold a ColorOcTree) or `.bt` file with OctoMap's own readers and summarise
/// it. The format is told by the file's first line. The node structure is checked first
/// (OctoMap alone silently returns a partial tree for a truncated file). Errors name the path:
/// missing file, not an OctoMap file, truncated or corrupt data, a `.ot` of another tree type.
pub fn read_octomap_info(path: &Path) -> Result<OctomapInfo, SlamError> {
    let path_str = path
        .to_str()
        .ok_or_else(|| SlamError::NonUtf8Path(path.to_owned()))?;
    Ok(ffi::read_octomap_info(path_str)?.into())
}

/// Let C++ write `path`'s temporary sibling, then sync it and rename it onto `path`.
fn write_atomically<F>(path: &Path, write: F) -> Result<(), SlamError>
where
    F: FnOnce(&str) -> Result<(), cxx::Exception>,
{
    let tmp = temporary_sibling(path);
    let tmp_str = tmp
        .to_str()
        .ok_or_else(|| SlamError::NonUtf8Path(path.to_owned()))?;
    if let Err(e) = write(tmp_str) {
        let _ = std::fs::remove_file(&tmp);
        return Err(SlamError::Write {
            path: path.to_owned(),
            message: e.what().to_owned(),
        });
    }
    if let Err(e) = std::fs::File::open(&tmp).and_then(|f| f.sync_all()) {
        let _ = std::fs::remove_file(&tmp);
        return Err(CoreError::io(path, e).into());
    }
    commit_temporary(&tmp, path)?;
    Ok(())
}
