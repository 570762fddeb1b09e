//! The one cxx bridge to the C++17 backend (`cpp/`). Only [`crate::slam`] uses it.
//!
//! Conventions: point buffers cross as slices (xyz interleaved `f32` metres, rgb interleaved
//! `u8`), opaque C++ objects live behind `UniquePtr`, and every C++ function that can fail is
//! `-> Result<T>`: it throws only `std::exception` types (the adapter in `cpp/src/ffi/` rethrows
//! anything else as `std::runtime_error`), which cxx turns into `Err(cxx::Exception)` carrying
//! the message. Paths are the exact files C++ writes or reads; atomic replacement is Rust's job.

#[cxx::bridge(namespace = "rdh::ffi")]
mod bridge {
    /// A coloured cloud as two flat buffers of equal point count.
    struct CloudBuffers {
        /// x0, y0, z0, x1, ... in metres.
        xyz: Vec<f32>,
        /// r0, g0, b0, r1, ...
        rgb: Vec<u8>,
    }

    /// A point or direction, metres.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct Vec3 {
        /// x.
        x: f64,
        /// y.
        y: f64,
        /// z.
        z: f64,
    }

    /// What an octree knows about a point of space.
    #[derive(Debug)]
    #[repr(u8)]
    enum VoxelState {
        /// Never observed (or outside the octree's range).
        Unknown,
        /// Observed free.
        Free,
        /// Observed occupied.
        Occupied,
    }

    /// Summary of an octree, in memory or read from a file.
    #[derive(Clone, Debug)]
    struct OctomapInfo {
        /// "ColorOcTree" or "OcTree".
        tree_type: String,
        /// Finest voxel edge, metres.
        resolution: f64,
        /// All nodes, inner and leaves.
        nodes: u64,
        /// Leaves (a pruned leaf counts once).
        leaves: u64,
        /// Leaves classified occupied.
        occupied_leaves: u64,
        /// Leaves classified free.
        free_leaves: u64,
        /// Finest-resolution voxels inside occupied leaves.
        occupied_voxels: u64,
        /// Finest-resolution voxels inside free leaves.
        free_voxels: u64,
        /// Occupied leaves with a colour set (ColorOcTree only).
        colored_leaves: u64,
        /// Mean colour of the coloured occupied leaves, 0 when none.
        mean_color: [f64; 3],
        /// Whether any voxel is occupied (the box is meaningful only then).
        has_occupied: bool,
        /// Lower corner of the box around the occupied voxels, metres.
        occupied_min: [f64; 3],
        /// Upper corner of the box around the occupied voxels, metres.
        occupied_max: [f64; 3],
    }

    unsafe extern "C++" {
        include!("rdh/ffi/dense.h");

        /// Statistical outlier removal over `k` neighbours, threshold mean + `stddev_mul` sigma.
        fn statistical_outlier_filter(
            xyz: &[f32],
            rgb: &[u8],
            k: usize,
            stddev_mul: f64,
        ) -> Result<CloudBuffers>;

        /// Voxel-grid downsampling with cubic voxels of `leaf` metres (centroids, mean colours).
        fn voxel_filter(xyz: &[f32], rgb: &[u8], leaf: f64) -> Result<CloudBuffers>;

        /// A ColorOcTree under construction.
        type OctomapBuilder;

        /// A new empty builder with voxels of `resolution` metres.
        fn new_octomap_builder(resolution: f64) -> Result<UniquePtr<OctomapBuilder>>;
        /// Point insertion: hits with colours, no ray casting.
        fn insert_points(self: Pin<&mut OctomapBuilder>, xyz: &[f32], rgb: &[u8]) -> Result<()>;
        /// Ray-cast insertion from `origin`; `max_range` < 0 means unlimited.
        fn insert_scan(
            self: Pin<&mut OctomapBuilder>,
            xyz: &[f32],
            rgb: &[u8],
            origin: Vec3,
            max_range: f64,
        ) -> Result<()>;
        /// Occupancy at a point.
        fn state_at(self: &OctomapBuilder, point: Vec3) -> VoxelState;
        /// Voxel edge, metres.
        fn resolution(self: &OctomapBuilder) -> f64;
        /// Summary of the map as it would be written.
        fn info(self: Pin<&mut OctomapBuilder>) -> Result<OctomapInfo>;
        /// Write the ColorOcTree to exactly this path.
        fn write_ot(self: Pin<&mut OctomapBuilder>, path: &str) -> Result<()>;
        /// Write the binary OcTree to exactly this path.
        fn write_bt(self: Pin<&mut OctomapBuilder>, path: &str) -> Result<()>;

        /// Read a `.ot` (ColorOcTree) or `.bt` file with OctoMap and summarise it.
        fn read_octomap_info(path: &str) -> Result<OctomapInfo>;
    }
}

// SAFETY: the C++ builder owns its octree exclusively, holds no thread-affine state and is
// never shared: moving it to another thread is fine (it stays !Sync, so no concurrent access).
unsafe impl Send for bridge::OctomapBuilder {}

pub(crate) use bridge::*;
