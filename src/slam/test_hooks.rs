//! Building blocks of the SLAM core called one at a time, so that tests can check them against
//! known answers: the Ceres costs' AutoDiff derivatives against central differences, the loop
//! transform's RANSAC on known point pairs, and local mapping's triangulation on one pair of
//! keyframes. A run never calls them; they exist with the cargo feature `test-hooks` (the
//! workspace's tests turn it on).

use super::pose::{from_vector, to_vector};
use super::{Pinhole, PoseObservation, SlamError};
use crate::ffi;
use nalgebra::{Isometry3, Point3};

pub use super::triangulation::{
    triangulate_keyframe_pair, NewPoint, PairTriangulation, TriangulationKeyframe,
};

/// AutoDiff Jacobians of a reprojection cost compared with central differences.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JacobianCheck {
    /// Largest absolute difference of a Jacobian entry.
    pub max_abs_error: f64,
    /// Frobenius norm of the difference over that of the AutoDiff Jacobian.
    pub relative_error: f64,
    /// Largest difference of the residuals themselves (should be 0).
    pub residual_difference: f64,
    /// Residuals of the cost: 2 (mono) or 3 (stereo).
    pub residuals: usize,
}

/// Check the Ceres cost of `observation` (the stereo cost when it has `u_right`, with `bf` and
/// `disparity_weight`, 0 = ORB-SLAM2's residual) at
/// `cam_from_world`: its AutoDiff Jacobian with respect to [angle-axis, translation] against
/// Ceres's central differences of the same functor. Errors: the point is behind the camera,
/// `sigma` <= 0.
pub fn check_reprojection_jacobian(
    observation: &PoseObservation,
    camera: &Pinhole,
    bf: f64,
    disparity_weight: f64,
    cam_from_world: &Isometry3<f64>,
) -> Result<JacobianCheck, SlamError> {
    let c = ffi::check_reprojection_jacobian(
        &observation.into(),
        camera,
        bf,
        disparity_weight,
        &to_vector(cam_from_world),
    )?;
    Ok(check_from(&c))
}

/// Derivative check of a two-block bundle-adjustment cost, one comparison per block.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaJacobianCheck {
    /// The pose block: [angle-axis, translation], 6 columns.
    pub pose: JacobianCheck,
    /// The point block: world coordinates, 3 columns.
    pub point: JacobianCheck,
}

fn check_from(c: &ffi::JacobianCheck) -> JacobianCheck {
    JacobianCheck {
        max_abs_error: c.max_abs_error,
        relative_error: c.relative_error,
        residual_difference: c.residual_difference,
        residuals: c.residuals,
    }
}

/// Check the bundle-adjustment cost of `observation` (the stereo cost when it has `u_right`,
/// with `bf` and `disparity_weight`) at `cam_from_world` and the point `observation.point_in_world`: its AutoDiff
/// Jacobians with respect to the pose and to the point against Ceres's central differences of
/// the same functor. Errors: the point is behind the camera, `sigma` <= 0.
pub fn check_ba_jacobian(
    observation: &PoseObservation,
    camera: &Pinhole,
    bf: f64,
    disparity_weight: f64,
    cam_from_world: &Isometry3<f64>,
) -> Result<BaJacobianCheck, SlamError> {
    let c = ffi::check_ba_jacobian(
        &observation.into(),
        camera,
        bf,
        disparity_weight,
        &to_vector(cam_from_world),
    )?;
    Ok(BaJacobianCheck {
        pose: check_from(&c.pose),
        point: check_from(&c.point),
    })
}

/// Derivative check of the pose-graph edge cost, per pose block.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseGraphJacobianCheck {
    /// The first pose (T_i).
    pub pose_i: JacobianCheck,
    /// The second pose (T_j).
    pub pose_j: JacobianCheck,
}

/// AutoDiff Jacobians of the pose-graph edge cost (measured T_i T_j^-1, poses T_c_w) against
/// central differences. Errors: `weight` <= 0.
pub fn check_pose_graph_jacobian(
    pose_i: &Isometry3<f64>,
    pose_j: &Isometry3<f64>,
    measured_i_from_j: &Isometry3<f64>,
    weight: f64,
) -> Result<PoseGraphJacobianCheck, SlamError> {
    let c = ffi::check_pose_graph_jacobian(
        &to_vector(pose_i),
        &to_vector(pose_j),
        &to_vector(measured_i_from_j),
        weight,
    )?;
    Ok(PoseGraphJacobianCheck {
        pose_i: check_from(&c.pose_i),
        pose_j: check_from(&c.pose_j),
    })
}

/// The loop transform's RANSAC result.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopTransform {
    /// Enough inliers were found.
    pub found: bool,
    /// T_c_w taking the world points onto the camera points.
    pub cam_from_world: Isometry3<f64>,
    /// Number of inliers.
    pub n_inliers: usize,
    /// One flag per pair.
    pub inliers: Vec<bool>,
}

/// SE(3) RANSAC of the loop transform on camera-frame points (their pixels are their
/// projections) and their world matches. Errors: lists of different lengths, a camera point
/// not in front of the camera, `bf` <= 0.
pub fn fit_loop_transform(
    in_camera: &[Point3<f64>],
    in_world: &[Point3<f64>],
    camera: &Pinhole,
    bf: f64,
) -> Result<LoopTransform, SlamError> {
    let v = |p: &Point3<f64>| ffi::Vec3 {
        x: p.x,
        y: p.y,
        z: p.z,
    };
    let c: Vec<ffi::Vec3> = in_camera.iter().map(v).collect();
    let w: Vec<ffi::Vec3> = in_world.iter().map(v).collect();
    let r = ffi::fit_loop_transform(&c, &w, camera, bf)?;
    Ok(LoopTransform {
        found: r.found,
        cam_from_world: from_vector(&r.cam_from_world),
        n_inliers: r.n_inliers,
        inliers: r.inliers,
    })
}
