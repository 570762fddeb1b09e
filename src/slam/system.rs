//! The SLAM core (C++: map, tracker, local mapping) behind a safe handle.
//!
//! Model: ORB-SLAM2's RGB-D pipeline written here (see `cpp/include/rdh/tracking/tracker.h` and
//! `cpp/include/rdh/mapping/local_mapping.h`): ORB features only on unmasked pixels, motion-model
//! / reference-keyframe / local-map tracking with Ceres pose optimisation, keyframes with points
//! from depth, local mapping (point culling, fusion, local bundle adjustment, keyframe culling)
//! run synchronously (a keyframe `mapping_delay_frames` frames after it is made), so a run is
//! repeatable. Images handed to
//! [`SlamSystem::track`] must be undistorted (pinhole) and of the settings' size.

mod loop_closing;
pub use loop_closing::{LoopClosingSettings, LoopCounters, LoopEvent};

use super::orb::OrbSettings;
use super::pose::{from_vector, Pinhole};
use super::vocabulary::Vocabulary;
use super::SlamError;
use crate::ffi;
use rdh_core::{StampedPose, Trajectory};

/// A map point as a viewer shows it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapPoint {
    /// World position, metres.
    pub position: [f32; 3],
    /// Still under the geometric check: it steers neither pose nor bundle adjustment yet.
    pub unverified: bool,
    /// Keyframes that observe it.
    pub observations: u32,
}

/// Settings of the core; defaults are ORB-SLAM2's RGB-D ones (see the settings file docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlamSettings {
    /// The undistorted camera the images are in.
    pub camera: Pinhole,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Virtual stereo baseline x fx (ORB-SLAM2's `Camera.bf`), pixels x metres.
    pub bf: f64,
    /// How much more a depth-backed keypoint's disparity `bf / z` is trusted than its pixel in
    /// pose and bundle adjustment; 0 keeps ORB-SLAM2's virtual right coordinate, weighed as a
    /// pixel (see `cpp/include/rdh/optim/reprojection.h`, `depth_residual`).
    pub disparity_weight: f64,
    /// Smallest depth accepted as a measurement, metres.
    pub min_depth: f64,
    /// Largest depth accepted as a measurement, metres.
    pub max_depth: f64,
    /// Close-point threshold (ORB-SLAM2's `ThDepth` x baseline), metres.
    pub close_depth: f64,
    /// ORB extractor.
    pub orb: OrbSettings,
    /// Depth-backed keypoints needed to initialise the map (and to start a new one).
    pub min_init_points: i32,
    /// A lost tracker tries relocalisation for this many frames; then the next frame with
    /// `min_init_points` depth-backed keypoints starts a new map, chained to the last tracked
    /// pose by the motion model. While it is young the new map moves into the old one as soon
    /// as a frame relocalises there; later loop closing merges them when it recognises a place
    /// (0 = relocalise only).
    pub relocalisation_frames: i32,
    /// A keyframe is due after at most this many frames (ORB-SLAM2: `Camera.fps`).
    pub max_frames_between_keyframes: i32,
    /// ... and not before this many.
    pub min_frames_between_keyframes: i32,
    /// Ratio test of the brute-force matching against the reference keyframe.
    pub brute_force_ratio: f32,
    /// The paper's rejection of brute-force matches beyond twice the minimum distance.
    pub min_distance_rejection: bool,
    /// Local bundle adjustment on.
    pub local_bundle_adjustment: bool,
    /// Keyframe culling on.
    pub keyframe_culling: bool,
    /// New points from keypoints matched in neighbouring keyframes (triangulated, or placed
    /// by the better depth) on.
    pub triangulation: bool,
    /// The mask's value 128 marks pixels the thermal camera does not see: their keypoints are
    /// used, but points made from them steer nothing until the geometric check verifies them.
    pub geometric_check: bool,
    /// Repeatable mode (local mapping synchronous, single-threaded Ceres); otherwise local
    /// mapping runs in its own thread.
    pub deterministic: bool,
    /// Repeatable mode: local mapping takes a keyframe this many frames after it was made and
    /// counts as busy to the keyframe decision until then, as the threaded mode's local mapping
    /// does while it works (which took 2–3 frames per keyframe there); 0 = at once.
    pub mapping_delay_frames: i32,
    /// Local bundle adjustment: the new keyframe and at most this many keyframes in all move
    /// (its strongest covisible ones); 0 = every covisible keyframe (ORB-SLAM2).
    pub ba_window_keyframes: i32,
    /// ... and at most this many of the keyframes outside the window that observe its points
    /// are held fixed (those with the most such observations); 0 = all of them.
    pub ba_fixed_keyframes: i32,
}

/// ORB-SLAM2's RGB-D virtual stereo baseline for a depth camera (Kinect-like), metres.
pub const DEFAULT_BASELINE_M: f64 = 0.08;
/// ORB-SLAM2's `ThDepth`: points nearer than this many baselines are close.
pub const DEFAULT_TH_DEPTH: f64 = 40.0;

impl SlamSettings {
    /// The defaults of every setting (the only place they are written; the settings file's
    /// defaults and the C++ core take them from here): ORB-SLAM2's RGB-D ones for a camera,
    /// `bf` = [`DEFAULT_BASELINE_M`] x fx, `ThDepth` [`DEFAULT_TH_DEPTH`] baselines, keyframes
    /// at least every 30 frames.
    pub fn for_camera(camera: Pinhole, width: usize, height: usize) -> Self {
        let baseline = DEFAULT_BASELINE_M;
        Self {
            camera,
            width,
            height,
            bf: baseline * camera.fx,
            disparity_weight: 0.0,
            min_depth: 0.1,
            max_depth: 8.0,
            close_depth: DEFAULT_TH_DEPTH * baseline,
            orb: OrbSettings::default(),
            min_init_points: 500,
            relocalisation_frames: 1,
            max_frames_between_keyframes: 30,
            min_frames_between_keyframes: 0,
            brute_force_ratio: 0.75,
            min_distance_rejection: false,
            local_bundle_adjustment: true,
            keyframe_culling: true,
            triangulation: true,
            geometric_check: false,
            deterministic: true,
            mapping_delay_frames: 2,
            ba_window_keyframes: 20,
            ba_fixed_keyframes: 20,
        }
    }
}

/// Tracking state of a frame (the bridge's type: the C++ core reports it as it is).
pub use crate::ffi::TrackingState;

/// Which initial tracking gave the frame its pose.
pub use crate::ffi::TrackingMethod;

/// What tracking one frame did, with per-stage times: the core's record as the bridge carries
/// it (fields documented in `src/ffi.rs`).
pub use crate::ffi::SlamFrameStats as FrameStats;

impl TrackingState {
    /// The state's name (as run.json writes it); `None` for a value the core never reports.
    pub fn name(self) -> Option<&'static str> {
        Some(match self {
            TrackingState::NotInitialized => "NotInitialized",
            TrackingState::Ok => "Ok",
            TrackingState::Lost => "Lost",
            _ => return None,
        })
    }
}

impl TrackingMethod {
    /// The method's name (as run.json writes it); `None` for a value the core never reports.
    pub fn name(self) -> Option<&'static str> {
        Some(match self {
            TrackingMethod::None => "None",
            TrackingMethod::MotionModel => "MotionModel",
            TrackingMethod::ReferenceKeyframe => "ReferenceKeyframe",
            TrackingMethod::Initialisation => "Initialisation",
            TrackingMethod::Relocalisation => "Relocalisation",
            TrackingMethod::NewMap => "NewMap",
            TrackingMethod::RejoinedMap => "RejoinedMap",
            _ => return None,
        })
    }
}

// By name, as a Rust enum would be; a value outside the declared ones (which the compile-time
// check of the bridge against the C++ enum rules out) is written as its number, not renamed.
fn serialize_code<S: serde::Serializer>(
    name: Option<&str>,
    repr: u8,
    s: S,
) -> Result<S::Ok, S::Error> {
    match name {
        Some(name) => s.serialize_str(name),
        None => s.serialize_u8(repr),
    }
}

impl serde::Serialize for TrackingState {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        serialize_code(self.name(), self.repr, s)
    }
}

impl serde::Serialize for TrackingMethod {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        serialize_code(self.name(), self.repr, s)
    }
}

// The tracker reads the person mask's values as they are.
const _: () = assert!(crate::ffi::MaskValue::Person.repr == rdh_mask::PERSON);
const _: () = assert!(crate::ffi::MaskValue::Unknown.repr == rdh_mask::UNKNOWN);
const _: () = assert!(crate::ffi::MaskValue::Static.repr == rdh_mask::STATIC);

impl FrameStats {
    /// Tracking time proper: the whole call minus local mapping (which runs in its own thread
    /// in ORB-SLAM2 and here synchronously only for repeatability).
    pub fn ms_tracking(&self) -> f64 {
        self.ms_total - self.ms_mapping
    }

    /// CPU time of tracking proper (see [`FrameStats::ms_tracking`]).
    pub fn cpu_ms_tracking(&self) -> f64 {
        self.cpu_ms_total - self.cpu_ms_mapping
    }
}

/// One keypoint of a tracked frame and its use.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackedKeypoint {
    /// Column, undistorted level-0 pixels.
    pub x: f32,
    /// Row.
    pub y: f32,
    /// Pyramid level.
    pub level: i32,
    /// Matched to a map point.
    pub matched: bool,
    /// Matched and kept by the pose optimisation.
    pub inlier: bool,
}

/// Local mapping counters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MappingStats {
    /// Keyframes processed.
    pub keyframes_processed: i64,
    /// Recent points culled.
    pub points_culled: i64,
    /// Points fused with neighbours.
    pub points_fused: i64,
    /// New points triangulated from keypoints matched in a neighbouring keyframe.
    pub points_triangulated: i64,
    /// New points of such matches placed by a keypoint's depth (more parallax than the rays).
    pub points_from_matched_depth: i64,
    /// Keyframes culled as redundant.
    pub keyframes_culled: i64,
    /// Keyframes mapped while another waited (their local BA left to the next).
    pub keyframes_hurried: i64,
    /// Local bundle adjustments solved.
    pub bundle_adjustments: i64,
    /// Local bundle adjustments Ceres could not solve (map kept as it was).
    pub bundle_adjustment_failures: i64,
    /// Observations dropped as BA outliers.
    pub ba_outliers_removed: i64,
    /// Time in local BA, ms.
    pub ms_bundle_adjustment: f64,
}

/// One local bundle adjustment: its window, what held it and what it cost.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LocalBaRecord {
    /// Tracked-frame index of the keyframe that started it.
    pub frame_index: i64,
    /// Keyframes whose poses moved (the new one included).
    pub window: i32,
    /// Keyframes held fixed (the strongest observers of the window's points outside it).
    pub fixed: i32,
    /// Points adjusted.
    pub points: i32,
    /// Observations in the problem.
    pub observations: i32,
    /// Gathering, solving and writing back, ms.
    pub ms: f64,
    /// Stopped early because a new keyframe arrived (threaded mode).
    pub aborted: bool,
    /// Dropped because a loop correction moved the map meanwhile (threaded mode).
    pub discarded: bool,
}

/// Where a frame's keypoints may come from (`MaskValue` per pixel: static, unknown = checked
/// before they steer the pose, person = none; pixels without colour are person too) and
/// whether the thermal mask found a person in the frame at all.
#[derive(Debug, Clone, Copy)]
pub struct FeatureMask<'a> {
    /// One value per pixel, row-major, of the settings' size.
    pub values: &'a [u8],
    /// The thermal mask found a person in the frame: the agreeing unverified points of a young
    /// map then refine the pose only within the chi-square bound.
    pub person_in_view: bool,
}

/// The SLAM core: hand it undistorted grey + depth frames in order; it keeps the map and the
/// trajectory. A whole run from a sequence folder is `examples/track_folder.rs`.
///
/// ```
/// use rdhslam::slam::{Pinhole, SlamSettings, SlamSystem, TrackingState};
///
/// let camera = Pinhole { fx: 365.0, fy: 365.0, cx: 256.0, cy: 212.0 };
/// let settings = SlamSettings::for_camera(camera, 512, 424);
/// let mut slam = SlamSystem::new(&settings)?;
/// // A blank frame has no keypoints: the map cannot start from it.
/// let (grey, depth) = (vec![128u8; 512 * 424], vec![0.0f32; 512 * 424]);
/// let stats = slam.track(&grey, &depth, None, 0.0)?;
/// assert_eq!(stats.state, TrackingState::NotInitialized);
/// assert_eq!(stats.n_features, 0);
/// assert!(slam.last_frame_pose().is_none());
/// // A frame of the wrong size is an error, not a crash.
/// assert!(slam.track(&grey[..100], &depth, None, 0.1).is_err());
/// # Ok::<(), rdhslam::slam::SlamError>(())
/// ```
pub struct SlamSystem {
    /// Never null: set from a successful `new_slam_system`. (`pub(super)`: the map-file
    /// methods live in `map_file.rs`.)
    pub(super) inner: cxx::UniquePtr<ffi::SlamSystem>,
    settings: SlamSettings,
}

impl std::fmt::Debug for SlamSystem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SlamSystem")
            .field("settings", &self.settings)
            .finish_non_exhaustive()
    }
}

impl SlamSystem {
    /// A new system. Errors: bad settings (the message names the value).
    pub fn new(settings: &SlamSettings) -> Result<Self, SlamError> {
        let s = to_ffi_settings(settings)?;
        let inner = ffi::new_slam_system(&s)?;
        if inner.is_null() {
            return Err(SlamError::Backend(
                "new_slam_system returned no system".to_owned(),
            ));
        }
        let mut system = Self {
            inner,
            settings: *settings,
        };
        // The core keeps no defaults of its own: loop closing starts with Rust's.
        system.configure_loop_closing(&LoopClosingSettings::default())?;
        Ok(system)
    }

    /// Give the system its place-recognition vocabulary: keyframes get bags of words and a
    /// lost frame is relocalised against the keyframe database (the whole map). Without one,
    /// relocalisation tries only the newest keyframes. Errors: called after the first frame.
    pub fn set_vocabulary(&mut self, vocabulary: &Vocabulary) -> Result<(), SlamError> {
        self.inner.pin_mut().set_vocabulary(vocabulary.ffi())?;
        Ok(())
    }

    /// The settings it runs with.
    pub fn settings(&self) -> &SlamSettings {
        &self.settings
    }

    /// Track one frame: row-major grey image and depth in metres (0 = none) of the settings'
    /// size; `mask` `None` or one of the same size.
    pub fn track(
        &mut self,
        gray: &[u8],
        depth_m: &[f32],
        mask: Option<FeatureMask<'_>>,
        timestamp: f64,
    ) -> Result<FrameStats, SlamError> {
        let (values, person_in_view) =
            mask.map_or((&[][..], false), |m| (m.values, m.person_in_view));
        Ok(self
            .inner
            .pin_mut()
            .track(gray, depth_m, values, person_in_view, timestamp)?)
    }

    /// Wait until local mapping has processed every keyframe (threaded mode; immediate in
    /// deterministic mode). Errors: local mapping failed.
    pub fn finish(&mut self) -> Result<(), SlamError> {
        self.inner.pin_mut().finish()?;
        Ok(())
    }

    /// The tracked frames with their latest poses (lost frames left out). Call
    /// [`SlamSystem::finish`] first in threaded mode for the final poses.
    pub fn camera_trajectory(&self) -> Trajectory {
        to_trajectory(self.inner.camera_trajectory())
    }

    /// The keyframes in the map with their optimised poses.
    pub fn keyframe_trajectory(&self) -> Trajectory {
        to_trajectory(self.inner.keyframe_trajectory())
    }

    /// The keypoints of the last frame given to [`Self::track`] (in the undistorted image)
    /// and what tracking made of each.
    pub fn last_frame_keypoints(&self) -> Vec<TrackedKeypoint> {
        self.inner
            .last_frame_keypoints()
            .iter()
            .map(|k| TrackedKeypoint {
                x: k.x,
                y: k.y,
                level: k.level,
                matched: k.matched,
                inlier: k.inlier,
            })
            .collect()
    }

    /// The pose tracking gave the last frame handed to [`Self::track`], camera to world, before
    /// any later optimisation moves it; `None` when that frame was not tracked.
    pub fn last_frame_pose(&self) -> Option<StampedPose> {
        let p = self.inner.last_frame_pose();
        p.tracked.then(|| StampedPose {
            timestamp: p.timestamp,
            world_from_cam: from_vector(&p.cam_from_world).inverse(),
        })
    }

    /// The map points now in the map, in id order. Errors: the copy could not be made.
    pub fn map_points(&self) -> Result<Vec<MapPoint>, SlamError> {
        Ok(self
            .inner
            .map_points()?
            .iter()
            .map(|p| MapPoint {
                position: [p.x, p.y, p.z],
                unverified: p.unverified,
                observations: u32::try_from(p.observations).unwrap_or(0),
            })
            .collect())
    }

    /// Local mapping counters so far.
    pub fn mapping_stats(&self) -> MappingStats {
        let c = self.inner.mapping_counters();
        MappingStats {
            keyframes_processed: c.keyframes_processed,
            points_culled: c.points_culled,
            points_fused: c.points_fused,
            points_triangulated: c.points_triangulated,
            points_from_matched_depth: c.points_from_matched_depth,
            keyframes_culled: c.keyframes_culled,
            keyframes_hurried: c.keyframes_hurried,
            bundle_adjustments: c.bundle_adjustments,
            bundle_adjustment_failures: c.bundle_adjustment_failures,
            ba_outliers_removed: c.ba_outliers_removed,
            ms_bundle_adjustment: c.ms_bundle_adjustment,
        }
    }
}

impl SlamSystem {
    /// Every local bundle adjustment so far, in order (call [`SlamSystem::finish`] first in
    /// threaded mode for all of them).
    pub fn local_ba_records(&self) -> Vec<LocalBaRecord> {
        self.inner
            .local_ba_records()
            .iter()
            .map(|r| LocalBaRecord {
                frame_index: r.frame_index,
                window: r.window,
                fixed: r.fixed,
                points: r.points,
                observations: r.observations,
                ms: r.ms,
                aborted: r.aborted,
                discarded: r.discarded,
            })
            .collect()
    }
}

fn to_trajectory(poses: Vec<ffi::SlamPose>) -> Trajectory {
    Trajectory::new(
        poses
            .iter()
            .filter(|p| p.tracked)
            .map(|p| StampedPose {
                timestamp: p.timestamp,
                world_from_cam: from_vector(&p.cam_from_world).inverse(),
            })
            .collect(),
    )
}

/// The bridge's form of the settings. Errors: an image size beyond `i32`.
pub(super) fn to_ffi_settings(settings: &SlamSettings) -> Result<ffi::SlamSettings, SlamError> {
    let size = |v: usize, what: &str| {
        i32::try_from(v)
            .map_err(|_| SlamError::InvalidArgument(format!("image {what} {v} is too large")))
    };
    Ok(ffi::SlamSettings {
        camera: settings.camera,
        width: size(settings.width, "width")?,
        height: size(settings.height, "height")?,
        bf: settings.bf,
        disparity_weight: settings.disparity_weight,
        min_depth: settings.min_depth,
        max_depth: settings.max_depth,
        close_depth: settings.close_depth,
        orb: (&settings.orb).into(),
        min_init_points: settings.min_init_points,
        relocalisation_frames: settings.relocalisation_frames,
        max_frames_between_keyframes: settings.max_frames_between_keyframes,
        min_frames_between_keyframes: settings.min_frames_between_keyframes,
        brute_force_ratio: settings.brute_force_ratio,
        min_distance_rejection: settings.min_distance_rejection,
        local_bundle_adjustment: settings.local_bundle_adjustment,
        keyframe_culling: settings.keyframe_culling,
        triangulation: settings.triangulation,
        geometric_check: settings.geometric_check,
        deterministic: settings.deterministic,
        mapping_delay_frames: settings.mapping_delay_frames,
        ba_window_keyframes: settings.ba_window_keyframes,
        ba_fixed_keyframes: settings.ba_fixed_keyframes,
    })
}
