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
        /// Weight of a depth-backed observation's disparity (0 = ORB-SLAM2's u_R residual).
        disparity_weight: f64,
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

    /// SLAM core settings (see `cpp/include/rdh/slam/settings.h`).
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct SlamSettings {
        /// The undistorted SLAM camera.
        camera: PinholeParams,
        /// Image width, pixels.
        width: i32,
        /// Image height, pixels.
        height: i32,
        /// Virtual stereo baseline x fx, pixels x metres.
        bf: f64,
        /// Weight of a depth-backed keypoint's disparity in pose and bundle adjustment
        /// (0 = ORB-SLAM2's u_R residual).
        disparity_weight: f64,
        /// Smallest depth accepted as a measurement, metres.
        min_depth: f64,
        /// Largest depth accepted as a measurement, metres.
        max_depth: f64,
        /// Points nearer than this are close (ORB-SLAM2's ThDepth x baseline), metres.
        close_depth: f64,
        /// ORB extractor.
        orb: OrbSettings,
        /// Depth-backed keypoints needed to initialise.
        min_init_points: i32,
        /// Frames a lost tracker relocalises before it starts a new map (0 = never).
        relocalisation_frames: i32,
        /// A keyframe is due after at most this many frames.
        max_frames_between_keyframes: i32,
        /// ... and not before this many.
        min_frames_between_keyframes: i32,
        /// Ratio test of reference-keyframe brute-force matching.
        brute_force_ratio: f32,
        /// The paper's rejection of matches beyond twice the minimum distance.
        min_distance_rejection: bool,
        /// Local bundle adjustment on.
        local_bundle_adjustment: bool,
        /// Keyframe culling on.
        keyframe_culling: bool,
        /// New points from keypoints matched in neighbouring keyframes on.
        triangulation: bool,
        /// Mask value 128 = unknown (no thermal view): keypoints used, points checked first.
        geometric_check: bool,
        /// Synchronous, repeatable mode.
        deterministic: bool,
        /// Repeatable mode: frames from a keyframe to its local mapping (busy meanwhile).
        mapping_delay_frames: i32,
        /// Local BA: keyframes that move, at most (0 = all covisible).
        ba_window_keyframes: i32,
        /// Local BA: keyframes held fixed, at most (0 = all that observe the window's points).
        ba_fixed_keyframes: i32,
    }

    /// Tracking state of a frame (C++ `rdh::tracking::TrackingState`).
    #[namespace = "rdh::tracking"]
    #[derive(Debug)]
    #[repr(u8)]
    enum TrackingState {
        /// No map yet (too little depth so far).
        NotInitialized,
        /// Tracked.
        Ok,
        /// Not tracked; the frame is left out of the trajectory.
        Lost,
    }

    /// Which initial tracking gave the frame its pose (C++ `rdh::tracking::TrackingMethod`).
    #[namespace = "rdh::tracking"]
    #[derive(Debug)]
    #[repr(u8)]
    enum TrackingMethod {
        /// Not tracked.
        None,
        /// Constant-velocity prediction, last frame's points by projection.
        MotionModel,
        /// Brute-force matching against the reference keyframe.
        ReferenceKeyframe,
        /// This frame started the map.
        Initialisation,
        /// Found again after being lost (place recognition with the vocabulary, else the
        /// newest keyframes).
        Relocalisation,
        /// Lost for longer than relocalisation tries: this frame started a new map, its pose
        /// the motion model's across the gap.
        NewMap,
        /// Tracked in a map started after a lost stretch and relocalised in an older map: the
        /// newer map moved into the older one's world, and the two are one.
        RejoinedMap,
    }

    /// Values of the feature mask `track` reads (C++ `rdh::tracking::MaskValue`).
    #[namespace = "rdh::tracking"]
    #[derive(Debug)]
    #[repr(u8)]
    enum MaskValue {
        /// Keypoints used.
        Static = 0,
        /// Keypoints used only once their points are checked (the geometric check), else
        /// none.
        Unknown = 128,
        /// No keypoints (a person, no colour, or unknown excluded).
        Person = 255,
    }

    /// What tracking one frame did (see `cpp/include/rdh/tracking/tracker.h`).
    #[derive(Clone, Copy, Debug, PartialEq, Serialize)]
    struct SlamFrameStats {
        /// State after the frame.
        state: TrackingState,
        /// A keyframe was made from this frame.
        keyframe: bool,
        /// The initial tracking that worked.
        method: TrackingMethod,
        /// ORB keypoints.
        n_features: i32,
        /// Keypoints with depth.
        n_with_depth: i32,
        /// Matches of the initial tracking.
        n_initial_matches: i32,
        /// Matches added by local-map tracking.
        n_local_matches: i32,
        /// Final pose inliers (verified points only).
        n_inliers: i32,
        /// Geometric check: matches of unverified points judged in this frame.
        n_unverified_matches: i32,
        /// ... of them within the chi-square bound at the pose the verified points gave.
        n_unverified_consistent: i32,
        /// Points verified by this frame.
        n_points_verified: i32,
        /// Keyframes in the map after the frame.
        n_keyframes: i32,
        /// Map points after the frame.
        n_map_points: i32,
        /// Keyframe decision: the reference keyframe's verified points seen by enough
        /// keyframes (a keyframe is due when the inliers fall below 75 % of them).
        n_reference_points: i32,
        /// ... close keypoints (nearer than ThDepth) tracked (a keyframe is due when fewer
        /// than 100 are tracked and more than 70 are not).
        n_close_tracked: i32,
        /// ... close keypoints not tracked.
        n_close_untracked: i32,
        /// Relocalisation candidates tried (lost frames only; from the place-recognition
        /// database with a vocabulary, else the newest keyframes).
        n_place_candidates: i32,
        /// Keyframe id whose match gave a relocalised frame its pose, -1 otherwise.
        relocalised_keyframe: i64,
        /// ORB extraction, ms.
        ms_extract: f64,
        /// Motion-model / reference-keyframe tracking, ms.
        ms_initial: f64,
        /// Local-map tracking, ms.
        ms_local_map: f64,
        /// Keyframe decision and creation, ms.
        ms_keyframe: f64,
        /// Local mapping (synchronous), ms.
        ms_mapping: f64,
        /// Whole call, ms.
        ms_total: f64,
        /// Thread CPU time of ORB extraction, ms. CPU time does not include waiting for a core,
        /// so on a loaded machine it estimates what the stage would take on an idle one.
        cpu_ms_extract: f64,
        /// Thread CPU time of synchronous local mapping, ms.
        cpu_ms_mapping: f64,
        /// Thread CPU time of the whole call, ms (as for `cpu_ms_extract`, without the waits).
        cpu_ms_total: f64,
    }

    /// One pose of a trajectory.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct SlamPose {
        /// Seconds.
        timestamp: f64,
        /// Whether the frame was tracked (the pose is meaningless otherwise).
        tracked: bool,
        /// T_c_w.
        cam_from_world: PoseVector,
    }

    /// One keypoint of the last tracked frame.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct TrackedKeypoint {
        /// Column, undistorted level-0 pixels.
        x: f32,
        /// Row.
        y: f32,
        /// Pyramid level.
        level: i32,
        /// Matched to a map point.
        matched: bool,
        /// Matched and kept by the pose optimisation.
        inlier: bool,
    }

    /// A map point as a viewer shows it.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct SlamMapPoint {
        /// World position, metres.
        x: f32,
        /// ...
        y: f32,
        /// ...
        z: f32,
        /// Still under the geometric check: it steers neither pose nor bundle adjustment yet.
        unverified: bool,
        /// Keyframes that observe it.
        observations: i32,
    }

    /// Counters of local mapping.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct MappingCounters {
        /// Keyframes processed.
        keyframes_processed: i64,
        /// Recent points culled.
        points_culled: i64,
        /// Points fused with neighbours.
        points_fused: i64,
        /// New points triangulated from keypoints matched in a neighbouring keyframe.
        points_triangulated: i64,
        /// New points of such matches placed by a keypoint's depth (more parallax than the rays).
        points_from_matched_depth: i64,
        /// Keyframes culled as redundant.
        keyframes_culled: i64,
        /// Keyframes mapped while another waited (their local BA left to the next).
        keyframes_hurried: i64,
        /// Local bundle adjustments solved.
        bundle_adjustments: i64,
        /// Local bundle adjustments Ceres could not solve (the map was kept as it was).
        bundle_adjustment_failures: i64,
        /// Observations dropped as BA outliers.
        ba_outliers_removed: i64,
        /// Time in local BA, ms.
        ms_bundle_adjustment: f64,
    }

    /// One local bundle adjustment.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct LocalBaRecord {
        /// Tracked-frame index of the keyframe that started it.
        frame_index: i64,
        /// Keyframes whose poses moved (the new one included).
        window: i32,
        /// Keyframes held fixed (observers of the window's points outside it).
        fixed: i32,
        /// Points adjusted.
        points: i32,
        /// Observations in the problem.
        observations: i32,
        /// Gathering, solving and writing back, ms.
        ms: f64,
        /// Stopped early because a new keyframe arrived (threaded mode).
        aborted: bool,
        /// Dropped because a loop correction moved the map meanwhile (threaded mode).
        discarded: bool,
    }

    /// Summary of a place-recognition vocabulary.
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    struct VocabularyInfo {
        /// Branching factor k.
        branching: i32,
        /// Depth L (levels below the root).
        depth: i32,
        /// Words (leaves).
        words: usize,
        /// Nodes, root included.
        nodes: usize,
        /// DBoW2 scoring type (0 = L1 norm).
        scoring_type: i32,
        /// DBoW2 weighting type (0 = TF-IDF).
        weighting_type: i32,
    }

    /// One entry of a bag-of-words vector.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct BowEntry {
        /// Word id.
        word: u32,
        /// Weight (the vector is L1-normalised).
        value: f64,
    }

    /// Vocabulary training options (see `cpp/include/rdh/place/vocabulary.h`).
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    struct VocabularyTrainOptions {
        /// Branching factor k, 2..=20.
        branching: i32,
        /// Depth L, 1..=10.
        depth: i32,
        /// Seed of the k-means++ initialisation.
        seed: u64,
        /// Assignment rounds per clustering at most.
        max_iterations: i32,
    }

    /// One relocalisation candidate of a keyframe-database query.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct PlaceMatch {
        /// The group's best keyframe.
        keyframe: i64,
        /// Its own L1 score against the query.
        score: f64,
        /// The score accumulated over its covisibility group.
        group_score: f64,
    }

    unsafe extern "C++" {
        include!("rdh/ffi/place.h");

        /// The keyframe database alone (tests of the relocalisation query).
        type PlaceDatabase;

        /// An empty database.
        fn new_place_database() -> UniquePtr<PlaceDatabase>;
        /// Add or replace a keyframe's bag of words.
        fn add(self: Pin<&mut PlaceDatabase>, keyframe: i64, bow: &[BowEntry]);
        /// Remove a keyframe (as when local mapping culls it).
        fn erase(self: Pin<&mut PlaceDatabase>, keyframe: i64);
        /// The covisible keyframes of a keyframe (stands in for the map's graph).
        fn set_covisibles(self: Pin<&mut PlaceDatabase>, keyframe: i64, covisibles: &[i64]);
        /// Keyframes in the database.
        fn size(self: &PlaceDatabase) -> usize;
        /// Relocalisation candidates for a bag of words, best group first.
        fn query(self: &PlaceDatabase, bow: &[BowEntry]) -> Vec<PlaceMatch>;

        /// A place-recognition vocabulary (DBoW2-style k-majority tree of ORB descriptors).
        type Vocabulary;

        /// Load a DBoW2 text file (ORB-SLAM2's `ORBvoc.txt` format); Err names file and line.
        fn load_vocabulary(path: &str) -> Result<UniquePtr<Vocabulary>>;
        /// Train from concatenated 32-byte descriptors, `counts[i]` of them from image i.
        fn train_vocabulary(
            descriptors: &[u8],
            counts: &[usize],
            options: &VocabularyTrainOptions,
        ) -> Result<UniquePtr<Vocabulary>>;
        /// Write the DBoW2 text file to exactly this path.
        fn save_text(self: &Vocabulary, path: &str) -> Result<()>;
        /// Sizes and types.
        fn info(self: &Vocabulary) -> VocabularyInfo;
        /// L1-normalised TF-IDF bag of words of concatenated 32-byte descriptors.
        fn bow_vector(self: &Vocabulary, descriptors: &[u8]) -> Result<Vec<BowEntry>>;
        /// DBoW2's L1 score of two BoW vectors, in [0, 1].
        fn bow_score(self: &Vocabulary, a: &[BowEntry], b: &[BowEntry]) -> f64;
    }

    unsafe extern "C++" {
        include!("rdh/tracking/tracking_codes.h");

        #[namespace = "rdh::tracking"]
        type TrackingState;
        #[namespace = "rdh::tracking"]
        type TrackingMethod;
        #[namespace = "rdh::tracking"]
        type MaskValue;
    }

    unsafe extern "C++" {
        include!("rdh/ffi/system.h");

        /// The SLAM core: map, tracker, local mapping.
        type SlamSystem;

        /// A new system; Err for bad settings.
        fn new_slam_system(settings: &SlamSettings) -> Result<UniquePtr<SlamSystem>>;

        /// Track one frame: grey 8-bit and depth in metres (0 = none) of the settings' size,
        /// `mask` empty or the same size (non-zero = no features); `person_in_view`: the
        /// thermal mask found a person in this frame.
        fn track(
            self: Pin<&mut SlamSystem>,
            gray: &[u8],
            depth: &[f32],
            mask: &[u8],
            person_in_view: bool,
            timestamp: f64,
        ) -> Result<SlamFrameStats>;

        /// Give the system its place-recognition vocabulary (before the first frame; Err
        /// after).
        fn set_vocabulary(self: Pin<&mut SlamSystem>, vocabulary: &Vocabulary) -> Result<()>;

        /// Wait for local mapping to process every queued keyframe (threaded mode); Err when
        /// it failed.
        fn finish(self: Pin<&mut SlamSystem>) -> Result<()>;
        /// Every frame with its latest pose.
        fn camera_trajectory(self: &SlamSystem) -> Vec<SlamPose>;
        /// The keyframes in the map with their optimised poses.
        fn keyframe_trajectory(self: &SlamSystem) -> Vec<SlamPose>;
        /// Local mapping counters.
        fn mapping_counters(self: &SlamSystem) -> MappingCounters;
        /// Every local bundle adjustment so far, in order.
        fn local_ba_records(self: &SlamSystem) -> Vec<LocalBaRecord>;
        /// The keypoints of the last frame given to `track` and what tracking made of each.
        fn last_frame_keypoints(self: &SlamSystem) -> Vec<TrackedKeypoint>;
        /// The pose tracking gave the last frame (`tracked` false when it was not tracked).
        fn last_frame_pose(self: &SlamSystem) -> SlamPose;
        /// The map points now in the map, in id order.
        fn map_points(self: &SlamSystem) -> Result<Vec<SlamMapPoint>>;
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

    }

    /// A camera pose of bundle adjustment.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct BaPose {
        /// T_c_w.
        cam_from_world: PoseVector,
        /// Held constant.
        fixed: bool,
    }

    /// One observation of point `point` by pose `pose` (indices into the BA inputs).
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct BaObservation {
        /// Index of the observing pose.
        pose: usize,
        /// Index of the observed point.
        point: usize,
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

    /// Bundle adjustment settings (see `cpp/include/rdh/optim/bundle_adjustment.h`).
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct BaSettings {
        /// Levenberg-Marquardt iterations of the robust first solve.
        iterations_first: i32,
        /// Iterations of the second solve (outliers removed, no robust loss).
        iterations_second: i32,
        /// Skip the second solve.
        single_round: bool,
        /// Chi-square threshold of monocular observations (2 DOF).
        chi2_mono: f64,
        /// Chi-square threshold of depth-backed observations (3 DOF).
        chi2_stereo: f64,
        /// Virtual stereo baseline x fx, pixels x metres.
        bf: f64,
        /// Weight of a depth-backed observation's disparity (0 = ORB-SLAM2's u_R residual).
        disparity_weight: f64,
        /// One thread, bit-for-bit repeatable.
        deterministic: bool,
    }

    /// Result of bundle adjustment, in input order.
    #[derive(Clone, Debug, PartialEq)]
    struct BaResult {
        /// The adjusted T_c_w of every pose (fixed ones unchanged).
        cam_from_world: Vec<PoseVector>,
        /// The adjusted points, world frame, metres.
        points_in_world: Vec<Vec3>,
        /// Per observation: inlier by chi-square at the final estimate.
        inliers: Vec<bool>,
        /// Number of inliers.
        n_inliers: usize,
        /// Ceres's initial cost of the last solve.
        initial_cost: f64,
        /// Ceres's final cost of the last solve.
        final_cost: f64,
    }

    unsafe extern "C++" {
        include!("rdh/ffi/ba.h");

        /// Bundle adjustment of poses and points (Huber solve, outlier removal, plain solve).
        fn bundle_adjust(
            poses: &[BaPose],
            points_in_world: &[Vec3],
            observations: &[BaObservation],
            camera: &PinholeParams,
            settings: &BaSettings,
        ) -> Result<BaResult>;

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

    // --- Map files: the sparse map saved and loaded (cpp/include/rdh/map/map_io.h).
    // C++ turns the map into bytes and back; Rust reads and writes the file (atomically).
    unsafe extern "C++" {
        include!("rdh/ffi/system.h");

        /// The map as map-file bytes, after local mapping has caught up.
        fn save_map(self: Pin<&mut SlamSystem>) -> Result<Vec<u8>>;
        /// Load map-file bytes before the first frame (after `set_vocabulary`); `name` names
        /// the file in errors. Err for a foreign, truncated, corrupt or mismatching file.
        fn load_map(
            self: Pin<&mut SlamSystem>,
            bytes: &[u8],
            name: &str,
            keep_mapping: bool,
        ) -> Result<()>;
    }

    // ---- Loop closing: settings, events, counters and checks of its parts. ----

    /// Loop closing settings (see `cpp/include/rdh/loop/loop_closing.h`).
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct LoopClosingSettings {
        /// Loop closing on.
        enabled: bool,
        /// Global bundle adjustment after each loop.
        global_bundle_adjustment: bool,
        /// Consecutive keyframes that must recognise the place.
        min_consistency: i32,
        /// Keyframes between two loops.
        min_keyframes_between: i32,
        /// BoW matches needed to try a candidate.
        min_bow_matches: i32,
        /// Inliers of the refined loop pose needed to accept it.
        min_inliers: i32,
    }

    /// One closed loop.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct LoopEventInfo {
        /// Tracked-frame index of the detecting keyframe.
        frame_index: i64,
        /// Its timestamp, seconds.
        timestamp: f64,
        /// Its keyframe id.
        keyframe: i64,
        /// The keyframe it matched on the other side of the loop.
        loop_keyframe: i64,
        /// That keyframe's tracked-frame index.
        loop_frame_index: i64,
        /// BoW-guided matches.
        bow_matches: i32,
        /// 3D-3D RANSAC inliers.
        ransac_inliers: i32,
        /// Inliers of the refined pose.
        inliers: i32,
        /// How far the keyframe moved, metres (camera centre).
        correction_m: f64,
        /// Its rotation correction, degrees.
        correction_deg: f64,
        /// Duplicated points fused.
        points_fused: i32,
        /// New covisibility edges across the loop.
        loop_edges: i32,
        /// Keyframes in the pose graph.
        graph_keyframes: i32,
        /// Edges of the pose graph.
        graph_edges: i32,
        /// Global BA finished and was applied.
        global_ba_done: bool,
        /// The loop joined two maps (a new one the tracker started after a lost stretch).
        merged_maps: bool,
        /// The poses chained across the lost stretches it closed proved nearly right, and
        /// the gap edges bent with the graph.
        gap_trusted: bool,
        /// Maps joined to the oldest one the loop touched (0 within one map).
        maps_joined: i32,
        /// Correction and pose graph, ms.
        ms_correction: f64,
        /// Global BA, ms.
        ms_global_ba: f64,
    }

    /// Counters of loop closing.
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct LoopCounters {
        /// Keyframes checked for a loop.
        keyframes_checked: i64,
        /// Consistent candidates found.
        consistent_candidates: i64,
        /// Candidates rejected by the geometric check (sum of the three stages).
        transform_rejected: i64,
        /// Rejected: too few BoW matches.
        rejected_bow: i64,
        /// Rejected: SE(3) RANSAC found no pose.
        rejected_ransac: i64,
        /// Rejected: too few inliers after projection search and pose optimisation.
        rejected_inliers: i64,
        /// Most BoW matches of a rejected candidate.
        best_rejected_bow: i32,
        /// Most RANSAC inliers of a rejected candidate.
        best_rejected_ransac: i32,
        /// Most refined inliers of a rejected candidate.
        best_rejected_inliers: i32,
        /// Loops closed.
        loops_closed: i64,
        /// Global bundle adjustments applied.
        global_bas: i64,
        /// Global bundle adjustments interrupted by a new loop.
        global_bas_interrupted: i64,
    }

    unsafe extern "C++" {
        include!("rdh/ffi/loop.h");

        /// Configure loop closing before the first frame; Err for bad values or after.
        fn configure_loop_closing(
            system: Pin<&mut SlamSystem>,
            settings: &LoopClosingSettings,
        ) -> Result<()>;
        /// Loops closed so far.
        fn loop_events(system: &SlamSystem) -> Vec<LoopEventInfo>;
        /// Loop closing counters.
        fn loop_counters(system: &SlamSystem) -> LoopCounters;
    }

    // Building blocks for tests (cargo feature `test-hooks`, `slam::test_hooks`): without the
    // feature neither these structs nor the functions exist, in Rust or in C++.

    /// AutoDiff Jacobians compared with central differences.
    #[cfg(feature = "test-hooks")]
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

    /// Derivative check of a two-block (pose, point) BA cost.
    #[cfg(feature = "test-hooks")]
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct BaJacobianCheck {
        /// The 6-column pose block.
        pose: JacobianCheck,
        /// The 3-column point block.
        point: JacobianCheck,
    }

    /// Derivative check of the pose-graph edge cost.
    #[cfg(feature = "test-hooks")]
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct PoseGraphJacobianCheck {
        /// The first pose block.
        pose_i: JacobianCheck,
        /// The second pose block.
        pose_j: JacobianCheck,
    }

    /// Result of the loop-transform RANSAC.
    #[cfg(feature = "test-hooks")]
    #[derive(Clone, Debug, PartialEq)]
    struct RigidFitResult {
        /// Enough inliers.
        found: bool,
        /// T_c_w found.
        cam_from_world: PoseVector,
        /// Inliers.
        n_inliers: usize,
        /// One flag per pair.
        inliers: Vec<bool>,
    }

    /// One keyframe for the triangulation check: pose, keypoints, their descriptors and depth.
    #[cfg(feature = "test-hooks")]
    struct TriangulationView {
        /// T_c_w.
        cam_from_world: PoseVector,
        /// Undistorted keypoints.
        keypoints: Vec<OrbKeypoint>,
        /// 32 bytes per keypoint.
        descriptors: Vec<u8>,
        /// Depth per keypoint, metres; 0 = none.
        depth: Vec<f32>,
    }

    /// A new map point made from keypoint `index_a` of one keyframe and `index_b` of the other.
    #[cfg(feature = "test-hooks")]
    #[derive(Clone, Copy, Debug, PartialEq)]
    struct TriangulatedPoint {
        /// Keypoint index in the first keyframe.
        index_a: usize,
        /// Keypoint index in the second keyframe.
        index_b: usize,
        /// World position, metres.
        position: Vec3,
        /// Triangulated from the two rays (else placed by a keypoint's depth).
        triangulated: bool,
    }

    /// What triangulation between two keyframes did.
    #[cfg(feature = "test-hooks")]
    struct TriangulationOutcome {
        /// 1 when the pair was searched, 0 when its baseline was too short.
        pairs: i64,
        /// Matches that passed the descriptor, epipolar and orientation tests.
        matches: i64,
        /// Points triangulated from the rays.
        triangulated: i64,
        /// Points placed by a keypoint's depth.
        from_depth: i64,
        /// The new points.
        points: Vec<TriangulatedPoint>,
    }

    unsafe extern "C++" {
        include!("rdh/ffi/test_hooks.h");

        /// Derivative check of the reprojection cost of one observation at `pose`.
        #[cfg(feature = "test-hooks")]
        fn check_reprojection_jacobian(
            observation: &PoseObservation,
            camera: &PinholeParams,
            bf: f64,
            disparity_weight: f64,
            pose: &PoseVector,
        ) -> Result<JacobianCheck>;
        /// Derivative check of the BA cost of `observation` (its point is the point block) at
        /// `pose`, both blocks.
        #[cfg(feature = "test-hooks")]
        fn check_ba_jacobian(
            observation: &PoseObservation,
            camera: &PinholeParams,
            bf: f64,
            disparity_weight: f64,
            pose: &PoseVector,
        ) -> Result<BaJacobianCheck>;
        /// AutoDiff against central differences for the pose-graph edge cost.
        #[cfg(feature = "test-hooks")]
        fn check_pose_graph_jacobian(
            pose_i: &PoseVector,
            pose_j: &PoseVector,
            measured_i_from_j: &PoseVector,
            weight: f64,
        ) -> Result<PoseGraphJacobianCheck>;
        /// SE(3) RANSAC of the loop transform (camera points, their world matches).
        #[cfg(feature = "test-hooks")]
        fn fit_loop_transform(
            in_camera: &[Vec3],
            in_world: &[Vec3],
            camera: &PinholeParams,
            bf: f64,
        ) -> Result<RigidFitResult>;
        /// Local mapping's triangulation of new points between two keyframes `a` and `b` of
        /// an otherwise empty map (no vocabulary: every free keypoint pair is a candidate).
        #[cfg(feature = "test-hooks")]
        fn triangulate_keyframe_pair(
            settings: &SlamSettings,
            a: &TriangulationView,
            b: &TriangulationView,
        ) -> Result<TriangulationOutcome>;
    }
}

// SAFETY: the C++ builder owns its octree exclusively, holds no thread-affine state and is
// never shared: moving it to another thread is fine (it stays !Sync, so no concurrent access).
unsafe impl Send for bridge::OctomapBuilder {}

// SAFETY: the odometry owns its state (settings, pose, reference frame) exclusively, holds no
// thread-affine state and is never shared; it stays !Sync.
unsafe impl Send for bridge::RgbdOdometry {}

// SAFETY: the system owns its map, tracker and local mapping exclusively; its mapping thread
// (threaded mode) only touches the system's own state under its private mutexes, and is joined
// on drop. Nothing is thread-affine, so moving the handle is fine; it stays !Sync.
unsafe impl Send for bridge::SlamSystem {}

// SAFETY: the vocabulary is immutable after construction (every method is const and reads
// only) and holds no thread-affine state, so moving or sharing it between threads is fine.
unsafe impl Send for bridge::Vocabulary {}
// SAFETY: see Send: only const reads of immutable data.
unsafe impl Sync for bridge::Vocabulary {}

// SAFETY: the database owns its index exclusively and holds no thread-affine state; moving it
// between threads is fine (it stays !Sync).
unsafe impl Send for bridge::PlaceDatabase {}

pub(crate) use bridge::*;
/// The tracking record, its codes and the pinhole are also the library's own types (see
/// `crate::slam`).
pub use bridge::{PinholeParams, SlamFrameStats, TrackingMethod, TrackingState};
