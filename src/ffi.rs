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

    /// ORB extractor settings (see `cpp/include/rdh/orb/types.h`).
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct OrbSettings {
        /// Total keypoint budget over all levels.
        n_features: i32,
        /// Scale between consecutive pyramid levels (> 1).
        scale_factor: f64,
        /// Pyramid levels.
        n_levels: i32,
        /// FAST threshold tried first in each cell.
        ini_fast_threshold: i32,
        /// FAST threshold for cells where the first found nothing.
        min_fast_threshold: i32,
        /// Edge of a FAST detection cell, level pixels.
        cell_size: i32,
    }

    /// One ORB keypoint, in level-0 pixels.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct OrbKeypoint {
        /// Column, level-0 pixels.
        x: f32,
        /// Row, level-0 pixels.
        y: f32,
        /// Pyramid level it was detected at.
        level: i32,
        /// Intensity-centroid orientation, radians in [0, 2 pi) (x right, y down).
        angle: f32,
        /// FAST score.
        response: f32,
        /// Diameter of the descriptor patch, level-0 pixels.
        size: f32,
    }

    /// Keypoints and their 32-byte descriptors, concatenated in keypoint order.
    struct OrbFeatures {
        /// The keypoints, level by level.
        keypoints: Vec<OrbKeypoint>,
        /// 32 bytes per keypoint.
        descriptors: Vec<u8>,
    }

    /// Brute-force Hamming matching options (see `cpp/include/rdh/orb/matcher.h`).
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct MatchOptions {
        /// Largest accepted Hamming distance (0..=256).
        max_distance: i32,
        /// Ratio test: best < ratio * second best; <= 0 disables it.
        ratio: f32,
        /// Keep only mutual nearest neighbours.
        cross_check: bool,
        /// The paper's rejection: keep distance <= max(2 d_min, min_distance_floor).
        min_distance_rejection: bool,
        /// Floor of the 2x-minimum-distance threshold.
        min_distance_floor: i32,
    }

    /// One descriptor match.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    struct DescriptorMatch {
        /// Index into the query descriptors.
        query: usize,
        /// Index into the train descriptors.
        train: usize,
        /// Hamming distance.
        distance: i32,
    }

    /// Pinhole intrinsics, pixels.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct PinholeParams {
        /// Focal length along x.
        fx: f64,
        /// Focal length along y.
        fy: f64,
        /// Principal point x.
        cx: f64,
        /// Principal point y.
        cy: f64,
    }

    /// A camera pose T_c_w (`cam_from_world`): p_c = R(angle_axis) p_w + translation.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct PoseVector {
        /// Rotation as angle-axis, radians.
        angle_axis: [f64; 3],
        /// Translation, metres.
        translation: [f64; 3],
    }

    /// One observation of a fixed world point for pose optimisation.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct PoseObservation {
        /// The point, world frame, metres.
        point_in_world: [f64; 3],
        /// Observed column, pixels.
        u: f64,
        /// Observed row, pixels.
        v: f64,
        /// Whether the observation is depth-backed (uses `u_right`).
        stereo: bool,
        /// Virtual right coordinate u - bf / depth (may be negative).
        u_right: f64,
        /// Pixel noise (scale_factor^level).
        sigma: f64,
    }

    /// Pose optimisation settings (see `cpp/include/rdh/optim/pose_optimizer.h`).
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct PoseOptimSettings {
        /// Rounds of solve + chi-square classification.
        rounds: i32,
        /// Levenberg-Marquardt iterations per round.
        iterations_per_round: i32,
        /// Chi-square threshold of monocular observations (2 DOF).
        chi2_mono: f64,
        /// Chi-square threshold of depth-backed observations (3 DOF).
        chi2_stereo: f64,
        /// Huber loss in the first two rounds.
        robust: bool,
        /// Virtual stereo baseline x fx, pixels x metres.
        bf: f64,
    }

    /// Result of pose optimisation.
    #[derive(Clone, Debug, PartialEq)]
    struct PoseResult {
        /// The optimised T_c_w.
        cam_from_world: PoseVector,
        /// Per observation: inlier after the last round.
        inliers: Vec<bool>,
        /// Number of inliers.
        n_inliers: usize,
        /// Ceres's final cost of the last round.
        final_cost: f64,
        /// Sum of the inliers' chi-square values at the final pose.
        inlier_chi2: f64,
    }

    /// AutoDiff Jacobians compared with central differences.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct JacobianCheck {
        /// Largest absolute difference of a Jacobian entry.
        max_abs_error: f64,
        /// Frobenius norm of the difference over that of the AutoDiff Jacobian.
        relative_error: f64,
        /// Largest difference of the residuals themselves.
        residual_difference: f64,
        /// Residuals of the cost (2 mono, 3 stereo).
        residuals: usize,
    }

    /// Frame-to-frame RGB-D odometry settings (see `cpp/include/rdh/tracking/rgbd_odometry.h`).
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct OdometrySettings {
        /// Virtual stereo baseline x fx, pixels x metres.
        bf: f64,
        /// Smallest depth accepted as a measurement, metres.
        min_depth: f64,
        /// Largest depth accepted as a measurement, metres.
        max_depth: f64,
        /// Ratio test of the matcher.
        match_ratio: f32,
        /// Largest accepted Hamming distance.
        match_max_distance: i32,
        /// PnP RANSAC inlier threshold, pixels.
        pnp_reprojection_px: f64,
        /// PnP RANSAC iterations.
        pnp_iterations: i32,
        /// PnP RANSAC confidence.
        pnp_confidence: f64,
        /// Final inliers needed to call a frame tracked (and depth-backed keypoints to start).
        min_inliers: i32,
    }

    /// What tracking one frame did.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct OdometryStep {
        /// T_c_w after this frame (the last tracked pose when not tracked).
        cam_from_world: PoseVector,
        /// Whether the frame was tracked (or initialised the world).
        tracked: bool,
        /// Whether this frame initialised the world.
        initialised: bool,
        /// ORB keypoints extracted.
        n_features: usize,
        /// Keypoints with a valid depth.
        n_with_depth: usize,
        /// Matches to the reference frame.
        n_matches: usize,
        /// PnP RANSAC inliers (0 when PnP failed).
        n_pnp_inliers: usize,
        /// Inliers after pose optimisation.
        n_inliers: usize,
    }

    unsafe extern "C++" {
        include!("rdh/ffi/odometry.h");

        /// Frame-to-frame RGB-D visual odometry.
        type RgbdOdometry;

        /// A new odometry for a pinhole camera.
        fn new_rgbd_odometry(
            camera: &PinholeParams,
            orb: &OrbSettings,
            settings: &OdometrySettings,
        ) -> Result<UniquePtr<RgbdOdometry>>;

        /// Track one frame: grey 8-bit and depth in metres (0 = none), same size; `mask` empty
        /// or the same size (non-zero = masked).
        fn track(
            self: Pin<&mut RgbdOdometry>,
            gray: &[u8],
            depth: &[f32],
            width: usize,
            height: usize,
            mask: &[u8],
        ) -> Result<OdometryStep>;
    }

    unsafe extern "C++" {
        include!("rdh/ffi/optim.h");

        /// Pose-only optimisation with Huber loss and chi-square outlier rounds.
        fn optimize_pose(
            observations: &[PoseObservation],
            camera: &PinholeParams,
            initial: &PoseVector,
            settings: &PoseOptimSettings,
        ) -> Result<PoseResult>;

        /// Derivative check of the reprojection cost of one observation at `pose`.
        fn check_reprojection_jacobian(
            observation: &PoseObservation,
            camera: &PinholeParams,
            bf: f64,
            pose: &PoseVector,
        ) -> Result<JacobianCheck>;
    }

    unsafe extern "C++" {
        include!("rdh/ffi/orb.h");

        /// ORB features of a `width` x `height` row-major grey image; `mask` is empty or the
        /// same size (non-zero = masked, no keypoint patch touches it).
        fn extract_orb(
            gray: &[u8],
            width: usize,
            height: usize,
            mask: &[u8],
            settings: &OrbSettings,
        ) -> Result<OrbFeatures>;

        /// Brute-force Hamming matching of two concatenated 32-byte descriptor buffers.
        fn match_descriptors(
            query: &[u8],
            train: &[u8],
            options: &MatchOptions,
        ) -> Result<Vec<DescriptorMatch>>;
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

// SAFETY: the odometry owns its state (settings, pose, reference frame) exclusively, holds no
// thread-affine state and is never shared; it stays !Sync.
unsafe impl Send for bridge::RgbdOdometry {}

pub(crate) use bridge::*;
