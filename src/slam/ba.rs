//! Bundle adjustment on Ceres (ORB-SLAM2's local bundle adjustment design, our code).
//!
//! Model: keyframe poses `cam_from_world` (T_c_w) and world points move together to minimise the
//! reprojection error of their observations, with the camera model of [`super::optimize_pose`]:
//! a pinhole camera (images undistorted before SLAM), two residuals for a monocular observation,
//! three for a depth-backed one (ORB-SLAM2's virtual right coordinate `u_R = u - bf / z`), all
//! divided by the observation's `sigma`, so squared norms are chi-square statistics.
//!
//! Rounds: Levenberg-Marquardt with a Huber loss (delta = sqrt(5.991) mono, sqrt(7.815) stereo)
//! over every observation in front of its camera; then each observation is classified by its
//! chi-square (and the point's depth) and the outliers are dropped before a second solve without
//! the robust loss (skipped with [`BaSettings::single_round`]). The final inlier flags are the
//! chi-square test at the final estimate, over all observations.
//!
//! Poses marked [`BaPose::fixed`] stay constant (they fix the gauge: a caller normally fixes at
//! least one, ORB-SLAM2 fixes the keyframes that see local points without being local); points
//! always move, also those seen only by fixed poses. Points and poses that no observation
//! touches come back unchanged. The solver is Ceres's sparse Schur complement (points
//! eliminated first); in the default deterministic mode it runs on one thread and the result
//! is bit-for-bit repeatable. The two-block Jacobians are checked against central differences
//! (`test_hooks::check_ba_jacobian`, cargo feature `test-hooks`).

use super::pose::{from_vector, to_vector};
use super::{Pinhole, SlamError};
use crate::ffi;
use nalgebra::{Isometry3, Point3};

/// A camera pose in the adjustment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaPose {
    /// T_c_w: maps world points into the camera.
    pub cam_from_world: Isometry3<f64>,
    /// Held constant.
    pub fixed: bool,
}

/// One observation of `points_in_world[point]` by `poses[pose]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaObservation {
    /// Index of the observing pose.
    pub pose: usize,
    /// Index of the observed point.
    pub point: usize,
    /// Observed pixel (u, v).
    pub pixel: [f64; 2],
    /// Virtual right coordinate `u - bf / depth` for a depth-backed observation.
    pub u_right: Option<f64>,
    /// Pixel noise (ORB-SLAM2: `scale_factor^level`), > 0.
    pub sigma: f64,
}

impl From<&BaObservation> for ffi::BaObservation {
    fn from(o: &BaObservation) -> Self {
        Self {
            pose: o.pose,
            point: o.point,
            u: o.pixel[0],
            v: o.pixel[1],
            stereo: o.u_right.is_some(),
            u_right: o.u_right.unwrap_or(0.0),
            sigma: o.sigma,
        }
    }
}

/// Settings of [`bundle_adjust`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaSettings {
    /// Levenberg-Marquardt iterations of the first (robust) solve (ORB-SLAM2: 5), 1..=1000.
    pub iterations_first: i32,
    /// Iterations of the second solve, outliers removed (ORB-SLAM2: 10), 1..=1000.
    pub iterations_second: i32,
    /// Skip the second solve (ORB-SLAM2 does when it is told to stop).
    pub single_round: bool,
    /// Chi-square threshold of monocular observations (95 %, 2 DOF: 5.991).
    pub chi2_mono: f64,
    /// Chi-square threshold of depth-backed observations (95 %, 3 DOF: 7.815).
    pub chi2_stereo: f64,
    /// Virtual stereo baseline x fx (pixels x metres); needed when any observation has
    /// `u_right`.
    pub bf: f64,
    /// How much more a depth-backed observation's disparity `u - u_right = bf / z` is trusted
    /// than its pixel; 0 keeps ORB-SLAM2's residual (`u_right` as noisy as a pixel).
    pub disparity_weight: f64,
    /// One thread, bit-for-bit repeatable results.
    pub deterministic: bool,
}

impl Default for BaSettings {
    /// ORB-SLAM2's local BA, `bf` = 0 (monocular only), deterministic.
    fn default() -> Self {
        Self {
            iterations_first: 5,
            iterations_second: 10,
            single_round: false,
            chi2_mono: 5.991,
            chi2_stereo: 7.815,
            bf: 0.0,
            disparity_weight: 0.0,
            deterministic: true,
        }
    }
}

/// Result of [`bundle_adjust`], in input order.
#[derive(Clone, Debug, PartialEq)]
pub struct BaResult {
    /// The adjusted T_c_w of every pose (fixed and unobserved ones unchanged).
    pub cam_from_world: Vec<Isometry3<f64>>,
    /// The adjusted points, world frame, metres (unobserved ones unchanged).
    pub points_in_world: Vec<Point3<f64>>,
    /// Per observation: chi-square below the threshold at the final estimate (and the point in
    /// front of the camera).
    pub inliers: Vec<bool>,
    /// Number of inliers.
    pub n_inliers: usize,
    /// Ceres's initial cost of the last solve (0.5 x sum of squared residuals).
    pub initial_cost: f64,
    /// Ceres's final cost of the last solve.
    pub final_cost: f64,
}

/// Adjust `poses` and `points_in_world` to the `observations`.
///
/// Errors ([`SlamError::Backend`], naming the culprit): no observations; an observation's pose
/// or point index out of range; non-finite poses, points or pixels; `sigma` not finite and > 0;
/// `u_right` without a positive `bf`; bad intrinsics or settings; a Ceres failure. Observations
/// whose point is behind the camera are not an error: they are left out and flagged outliers
/// (so all of them being behind gives an unchanged estimate with no inliers).
pub fn bundle_adjust(
    poses: &[BaPose],
    points_in_world: &[Point3<f64>],
    observations: &[BaObservation],
    camera: &Pinhole,
    settings: &BaSettings,
) -> Result<BaResult, SlamError> {
    let ps: Vec<ffi::BaPose> = poses
        .iter()
        .map(|p| ffi::BaPose {
            cam_from_world: to_vector(&p.cam_from_world),
            fixed: p.fixed,
        })
        .collect();
    let pts: Vec<ffi::Vec3> = points_in_world
        .iter()
        .map(|p| ffi::Vec3 {
            x: p.x,
            y: p.y,
            z: p.z,
        })
        .collect();
    let obs: Vec<ffi::BaObservation> = observations.iter().map(Into::into).collect();
    let s = ffi::BaSettings {
        iterations_first: settings.iterations_first,
        iterations_second: settings.iterations_second,
        single_round: settings.single_round,
        chi2_mono: settings.chi2_mono,
        chi2_stereo: settings.chi2_stereo,
        bf: settings.bf,
        disparity_weight: settings.disparity_weight,
        deterministic: settings.deterministic,
    };
    let r = ffi::bundle_adjust(&ps, &pts, &obs, camera, &s)?;
    Ok(BaResult {
        // A pose C++ did not move (fixed or unobserved) comes back as the caller's own value:
        // the angle-axis round trip is not bit-exact.
        cam_from_world: r
            .cam_from_world
            .iter()
            .zip(&ps)
            .zip(poses)
            .map(|((out, sent), p)| {
                if out == &sent.cam_from_world {
                    p.cam_from_world
                } else {
                    from_vector(out)
                }
            })
            .collect(),
        points_in_world: r
            .points_in_world
            .iter()
            .map(|p| Point3::new(p.x, p.y, p.z))
            .collect(),
        inliers: r.inliers,
        n_inliers: r.n_inliers,
        initial_cost: r.initial_cost,
        final_cost: r.final_cost,
    })
}
