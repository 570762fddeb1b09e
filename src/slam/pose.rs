//! Pose-only optimisation on Ceres (ORB-SLAM2's motion-only bundle adjustment, our code).
//!
//! Model: a pinhole camera (images undistorted before SLAM) at `cam_from_world` (T_c_w) observes
//! fixed world points. A monocular observation has two residuals (pixel minus projection); a
//! depth-backed one adds ORB-SLAM2's virtual-stereo right coordinate `u_R = u - bf / z`
//! (three residuals). Residuals are divided by the observation's `sigma` (ORB-SLAM2:
//! `scale_factor^level`), so squared norms are chi-square statistics. Each of `rounds` rounds
//! runs Levenberg-Marquardt over the current inliers (Huber loss with delta = sqrt(threshold)
//! in the first two rounds), then reclassifies every observation by chi-square against 5.991
//! (mono, 2 DOF) or 7.815 (stereo, 3 DOF). Ceres AutoDiff Jacobians are checked against
//! central differences (`test_hooks::check_reprojection_jacobian`, cargo feature `test-hooks`).

use super::SlamError;
use crate::ffi;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// Pinhole intrinsics, pixels: the bridge's own struct, so the one type crosses as it is.
pub use crate::ffi::PinholeParams as Pinhole;

/// One observation of a fixed world point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseObservation {
    /// The point, world frame, metres.
    pub point_in_world: Point3<f64>,
    /// Observed pixel (u, v).
    pub pixel: [f64; 2],
    /// Virtual right coordinate `u - bf / depth` for a depth-backed observation.
    pub u_right: Option<f64>,
    /// Pixel noise (ORB-SLAM2: `scale_factor^level`), > 0.
    pub sigma: f64,
}

impl From<&PoseObservation> for ffi::PoseObservation {
    fn from(o: &PoseObservation) -> Self {
        Self {
            point_in_world: [o.point_in_world.x, o.point_in_world.y, o.point_in_world.z],
            u: o.pixel[0],
            v: o.pixel[1],
            stereo: o.u_right.is_some(),
            u_right: o.u_right.unwrap_or(0.0),
            sigma: o.sigma,
        }
    }
}

/// Settings of [`optimize_pose`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseOptimSettings {
    /// Rounds of solve + classification (ORB-SLAM2: 4).
    pub rounds: i32,
    /// Levenberg-Marquardt iterations per round (ORB-SLAM2: 10).
    pub iterations_per_round: i32,
    /// Chi-square threshold of monocular observations (95 %, 2 DOF: 5.991).
    pub chi2_mono: f64,
    /// Chi-square threshold of depth-backed observations (95 %, 3 DOF: 7.815).
    pub chi2_stereo: f64,
    /// Huber loss in the first two rounds.
    pub robust: bool,
    /// Virtual stereo baseline x fx (pixels x metres); needed when any observation has
    /// `u_right`.
    pub bf: f64,
    /// How much more a depth-backed observation's disparity `u - u_right = bf / z` is trusted
    /// than its pixel; 0 keeps ORB-SLAM2's residual (`u_right` as noisy as a pixel).
    pub disparity_weight: f64,
}

impl Default for PoseOptimSettings {
    /// ORB-SLAM2's values, `bf` = 0 (monocular only).
    fn default() -> Self {
        Self {
            rounds: 4,
            iterations_per_round: 10,
            chi2_mono: 5.991,
            chi2_stereo: 7.815,
            robust: true,
            bf: 0.0,
            disparity_weight: 0.0,
        }
    }
}

/// Result of [`optimize_pose`].
#[derive(Clone, Debug, PartialEq)]
pub struct PoseEstimate {
    /// The optimised pose T_c_w.
    pub cam_from_world: Isometry3<f64>,
    /// Per observation: inlier after the last round.
    pub inliers: Vec<bool>,
    /// Number of inliers.
    pub n_inliers: usize,
    /// Ceres's final cost of the last round (0.5 x sum of robustified squared residuals).
    pub final_cost: f64,
    /// Sum of the inliers' chi-square values at the final pose.
    pub inlier_chi2: f64,
}

pub(super) fn to_vector(pose: &Isometry3<f64>) -> ffi::PoseVector {
    let aa = pose.rotation.scaled_axis();
    let t = pose.translation.vector;
    ffi::PoseVector {
        angle_axis: [aa.x, aa.y, aa.z],
        translation: [t.x, t.y, t.z],
    }
}

pub(super) fn from_vector(p: &ffi::PoseVector) -> Isometry3<f64> {
    let [ax, ay, az] = p.angle_axis;
    let [tx, ty, tz] = p.translation;
    Isometry3::from_parts(
        Translation3::new(tx, ty, tz),
        UnitQuaternion::from_scaled_axis(Vector3::new(ax, ay, az)),
    )
}

/// Optimise `cam_from_world` from `initial` against fixed world points.
///
/// Errors: fewer than 3 observations, non-finite values, `sigma` <= 0, `u_right` without a
/// positive `bf`, bad intrinsics or settings, a Ceres failure.
pub fn optimize_pose(
    observations: &[PoseObservation],
    camera: &Pinhole,
    initial: &Isometry3<f64>,
    settings: &PoseOptimSettings,
) -> Result<PoseEstimate, SlamError> {
    let obs: Vec<ffi::PoseObservation> = observations.iter().map(Into::into).collect();
    let s = ffi::PoseOptimSettings {
        rounds: settings.rounds,
        iterations_per_round: settings.iterations_per_round,
        chi2_mono: settings.chi2_mono,
        chi2_stereo: settings.chi2_stereo,
        robust: settings.robust,
        bf: settings.bf,
        disparity_weight: settings.disparity_weight,
    };
    let r = ffi::optimize_pose(&obs, camera, &to_vector(initial), &s)?;
    Ok(PoseEstimate {
        cam_from_world: from_vector(&r.cam_from_world),
        inliers: r.inliers,
        n_inliers: r.n_inliers,
        final_cost: r.final_cost,
        inlier_chi2: r.inlier_chi2,
    })
}
