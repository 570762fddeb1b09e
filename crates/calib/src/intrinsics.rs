//! Intrinsics of one camera from chessboard views: OpenCV's `calibrateCamera` (Zhang's method
//! followed by Levenberg–Marquardt on the total reprojection error).
//!
//! Model: the pinhole camera with Brown–Conrady distortion of [`rdh_core::camera`]. By default
//! only the radial k1, k2 are estimated (the paper's model; p1 = p2 = k3 = 0); the tangential
//! p1, p2 and the radial k3 can be freed, and the aspect ratio fx/fy can be fixed at 1.
//! Every view needs the complete board. Per view the result holds the board pose
//! `cam_from_board` and the view's RMS reprojection error.

use crate::board::Board;
use crate::cv::{camera_from_mats, from_points2f, points2f, points3f, pose_from_rt};
use crate::error::{CalibError, Result};
use nalgebra::Point2;
use opencv::calib3d;
use opencv::core::{
    no_array, Mat, Point2f, Point3f, Size, TermCriteria, TermCriteria_Type, Vector, CV_64F,
};
use opencv::prelude::*;
use rdh_core::{PinholeCamera, Pose};
use serde::Serialize;

/// Views needed to calibrate a camera.
pub const MIN_VIEWS: usize = 3;

/// Which parameters `calibrateCamera` estimates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct IntrinsicsOptions {
    /// Estimate the tangential p1, p2 (default: fixed at 0).
    pub tangential: bool,
    /// Estimate the radial k3 (default: fixed at 0).
    pub k3: bool,
    /// Keep fx = fy (OpenCV's `CALIB_FIX_ASPECT_RATIO` with ratio 1).
    pub fix_aspect_ratio: bool,
}

impl IntrinsicsOptions {
    /// The OpenCV flags.
    pub fn flags(&self) -> i32 {
        // LU instead of SVD for the normal equations: several times faster, and the problem
        // is well conditioned with complete boards.
        let mut flags = calib3d::CALIB_USE_LU;
        if !self.tangential {
            flags |= calib3d::CALIB_ZERO_TANGENT_DIST;
        }
        if !self.k3 {
            flags |= calib3d::CALIB_FIX_K3;
        }
        if self.fix_aspect_ratio {
            flags |= calib3d::CALIB_FIX_ASPECT_RATIO;
        }
        flags
    }
}

/// The calibrated camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Intrinsics {
    /// Intrinsics, distortion and image size.
    pub camera: PinholeCamera,
    /// RMS reprojection error over all corners of all views, pixels.
    pub rms: f64,
    /// Standard deviations of fx, fy, cx, cy estimated by OpenCV from the residuals, pixels.
    pub std_dev: [f64; 4],
    /// RMS reprojection error per view, pixels (same order as the input).
    pub per_view_rms: Vec<f64>,
    /// Board pose per view.
    pub cam_from_board: Vec<Pose>,
}

/// Calibrate one camera from complete board detections (one corner list per view).
pub fn calibrate_intrinsics(
    name: &str,
    board: &Board,
    views: &[&[Point2<f64>]],
    size: (usize, usize),
    options: &IntrinsicsOptions,
) -> Result<Intrinsics> {
    if views.len() < MIN_VIEWS {
        return Err(CalibError::NotEnoughViews {
            what: name.to_string(),
            usable: views.len(),
            needed: MIN_VIEWS,
            detail: String::new(),
        });
    }
    if let Some(v) = views.iter().find(|v| v.len() != board.len()) {
        return Err(CalibError::Invalid(format!(
            "{name}: a view has {} corners, the board has {}",
            v.len(),
            board.len()
        )));
    }
    let object = points3f(&board.object_points());
    let object_points: Vector<Vector<Point3f>> = views.iter().map(|_| object.clone()).collect();
    let image_points: Vector<Vector<Point2f>> = views.iter().map(|v| points2f(v)).collect();
    let mut k = Mat::eye(3, 3, CV_64F)?.to_mat()?;
    let mut dist = Mat::zeros(1, 5, CV_64F)?.to_mat()?;
    let (mut rvecs, mut tvecs) = (Vector::<Mat>::new(), Vector::<Mat>::new());
    let (mut per_view, mut std_intrinsics) = (Mat::default(), Mat::default());
    let criteria = TermCriteria::new(
        TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
        100,
        f64::EPSILON,
    )?;
    let rms = calib3d::calibrate_camera_extended(
        &object_points,
        &image_points,
        Size::new(size.0 as i32, size.1 as i32),
        &mut k,
        &mut dist,
        &mut rvecs,
        &mut tvecs,
        &mut std_intrinsics,
        &mut no_array(),
        &mut per_view,
        options.flags(),
        criteria,
    )?;
    let camera = camera_from_mats(size.0, size.1, &k, &dist)?;
    if !(rms.is_finite() && camera.fx > 0.0 && camera.fy > 0.0) {
        return Err(CalibError::Numerical(format!(
            "{name}: calibrateCamera did not converge (RMS {rms})"
        )));
    }
    let cam_from_board = rvecs
        .iter()
        .zip(tvecs.iter())
        .map(|(r, t)| pose_from_rt(&r, &t))
        .collect::<Result<Vec<_>>>()?;
    let per_view_rms = crate::cv::mat_values(&per_view)?;
    let sd = crate::cv::mat_values(&std_intrinsics)?;
    let std_dev = [0, 1, 2, 3].map(|i| sd.get(i).copied().unwrap_or(f64::NAN));
    Ok(Intrinsics {
        camera,
        rms,
        std_dev,
        per_view_rms,
        cam_from_board,
    })
}

/// Project the board through a camera at a pose (pixels, board order).
pub fn project_board(
    board: &Board,
    camera: &PinholeCamera,
    cam_from_board: &Pose,
) -> Result<Vec<Point2<f64>>> {
    let (r, t) = crate::cv::rt_from_pose(cam_from_board)?;
    let mut out = Vector::<Point2f>::new();
    calib3d::project_points_def(
        &points3f(&board.object_points()),
        &r,
        &t,
        &camera.k_mat()?,
        &camera.distortion_mat()?,
        &mut out,
    )?;
    Ok(from_points2f(&out))
}

/// RMS distance between two corner lists, pixels.
pub fn rms_between(a: &[Point2<f64>], b: &[Point2<f64>]) -> f64 {
    let n = a.len().min(b.len()).max(1);
    let sum: f64 = a.iter().zip(b).map(|(p, q)| (p - q).norm_squared()).sum();
    (sum / n as f64).sqrt()
}

/// Board pose from one view with known intrinsics (`solvePnP`, iterative LM).
pub fn board_pose(board: &Board, camera: &PinholeCamera, corners: &[Point2<f64>]) -> Result<Pose> {
    let (mut r, mut t) = (Mat::default(), Mat::default());
    let ok = calib3d::solve_pnp(
        &points3f(&board.object_points()),
        &points2f(corners),
        &camera.k_mat()?,
        &camera.distortion_mat()?,
        &mut r,
        &mut t,
        false,
        calib3d::SOLVEPNP_ITERATIVE,
    )?;
    if !ok {
        return Err(CalibError::Numerical("solvePnP failed".into()));
    }
    pose_from_rt(&r, &t)
}
