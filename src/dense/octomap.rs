//! The dense map's OctoMap ColorOcTree ([`OctomapBuilder`], 1.5 cm by default), written as
//! `map.ot` (ColorOcTree, octovis) and `map.bt` (binary OcTree for ROS `octomap_server`), and
//! the reader that summarises such files ([`read_octomap_info`]).

use super::cloud::ColoredCloud;
use crate::ffi;
use crate::slam::{write_atomically, SlamError};
use std::path::Path;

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
