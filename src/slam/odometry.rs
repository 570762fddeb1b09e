//! Frame-to-frame RGB-D visual odometry (the first building block of tracking; no map,
//! keyframes, motion model or relocalisation yet).
//!
//! Per frame: ORB features on the static pixels; the last tracked frame's keypoints with depth
//! become world points (with that frame's pose); brute-force Hamming matching with a ratio test;
//! `cv::solvePnPRansac` for the initial pose, then the Ceres pose optimiser ([`super::optimize_pose`]'s
//! model, with virtual-stereo residuals where the new frame has depth). A frame with too few
//! inliers is reported untracked and the next frame is tried against the last tracked one. The
//! first frame with enough depth-backed keypoints defines the world frame.

use super::pose::Pinhole;
use super::{OrbSettings, SlamError};
use crate::ffi;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// Settings of [`RgbdOdometry`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdometrySettings {
    /// Virtual stereo baseline x fx (pixels x metres); weights the depth residual.
    pub bf: f64,
    /// Smallest depth accepted as a measurement, metres.
    pub min_depth: f64,
    /// Largest depth accepted as a measurement, metres.
    pub max_depth: f64,
    /// Ratio test of the matcher (0, 1].
    pub match_ratio: f32,
    /// Largest accepted Hamming distance.
    pub match_max_distance: i32,
    /// PnP RANSAC inlier threshold, pixels.
    pub pnp_reprojection_px: f64,
    /// PnP RANSAC iterations.
    pub pnp_iterations: i32,
    /// PnP RANSAC confidence, (0, 1).
    pub pnp_confidence: f64,
    /// Final inliers needed to call a frame tracked (>= 6), and depth-backed keypoints needed to
    /// initialise.
    pub min_inliers: i32,
}

impl Default for OdometrySettings {
    /// An 8 cm virtual baseline at fx = 585, depth 0.1..6 m, ratio 0.8, distance <= 80, PnP
    /// 3 px / 200 iterations / 0.999, 20 inliers.
    fn default() -> Self {
        Self {
            bf: 0.08 * 585.0,
            min_depth: 0.1,
            max_depth: 6.0,
            match_ratio: 0.8,
            match_max_distance: 80,
            pnp_reprojection_px: 3.0,
            pnp_iterations: 200,
            pnp_confidence: 0.999,
            min_inliers: 20,
        }
    }
}

/// What tracking one frame did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdometryStep {
    /// The camera pose after this frame (the last tracked pose when not tracked).
    pub world_from_cam: Isometry3<f64>,
    /// Whether the frame was tracked (or initialised the world).
    pub tracked: bool,
    /// Whether this frame initialised the world.
    pub initialised: bool,
    /// ORB keypoints extracted.
    pub n_features: usize,
    /// Keypoints with a valid depth.
    pub n_with_depth: usize,
    /// Matches to the reference frame.
    pub n_matches: usize,
    /// PnP RANSAC inliers (0 when PnP failed).
    pub n_pnp_inliers: usize,
    /// Inliers after pose optimisation.
    pub n_inliers: usize,
}

/// The odometry state (the C++ object behind the bridge).
pub struct RgbdOdometry {
    /// Never null: set from a successful `new_rgbd_odometry`.
    inner: cxx::UniquePtr<ffi::RgbdOdometry>,
}

impl std::fmt::Debug for RgbdOdometry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RgbdOdometry").finish_non_exhaustive()
    }
}

impl RgbdOdometry {
    /// A new odometry for an undistorted pinhole camera. Errors: bad intrinsics or settings.
    pub fn new(
        camera: &Pinhole,
        orb: &OrbSettings,
        settings: &OdometrySettings,
    ) -> Result<Self, SlamError> {
        let s = ffi::OdometrySettings {
            bf: settings.bf,
            min_depth: settings.min_depth,
            max_depth: settings.max_depth,
            match_ratio: settings.match_ratio,
            match_max_distance: settings.match_max_distance,
            pnp_reprojection_px: settings.pnp_reprojection_px,
            pnp_iterations: settings.pnp_iterations,
            pnp_confidence: settings.pnp_confidence,
            min_inliers: settings.min_inliers,
        };
        let inner = ffi::new_rgbd_odometry(camera, &orb.into(), &s)?;
        if inner.is_null() {
            return Err(SlamError::Backend(
                "new_rgbd_odometry returned no odometry".to_owned(),
            ));
        }
        Ok(Self { inner })
    }

    /// Track one frame: row-major grey image and depth in metres (0 = no measurement), both
    /// `width` x `height`; `mask` `None` or the same size (non-zero = masked).
    /// Errors: buffer sizes that do not match.
    pub fn track(
        &mut self,
        gray: &[u8],
        depth_m: &[f32],
        width: usize,
        height: usize,
        mask: Option<&[u8]>,
    ) -> Result<OdometryStep, SlamError> {
        let s = self
            .inner
            .pin_mut()
            .track(gray, depth_m, width, height, mask.unwrap_or(&[]))?;
        let [ax, ay, az] = s.cam_from_world.angle_axis;
        let [tx, ty, tz] = s.cam_from_world.translation;
        let cam_from_world = Isometry3::from_parts(
            Translation3::new(tx, ty, tz),
            UnitQuaternion::from_scaled_axis(Vector3::new(ax, ay, az)),
        );
        Ok(OdometryStep {
            world_from_cam: cam_from_world.inverse(),
            tracked: s.tracked,
            initialised: s.initialised,
            n_features: s.n_features,
            n_with_depth: s.n_with_depth,
            n_matches: s.n_matches,
            n_pnp_inliers: s.n_pnp_inliers,
            n_inliers: s.n_inliers,
        })
    }
}
