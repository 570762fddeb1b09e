//! Conversions between nalgebra / rdh_core types and OpenCV's (crate-private glue).

use crate::error::{CalibError, Result};
use nalgebra::{Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use opencv::core::{Mat, Point2f, Point3f, Vector, CV_64F};
use opencv::prelude::*;
use rdh_core::{Distortion, PinholeCamera, Pose};

/// Image points as OpenCV float points.
pub(crate) fn points2f(points: &[Point2<f64>]) -> Vector<Point2f> {
    points
        .iter()
        .map(|p| Point2f::new(p.x as f32, p.y as f32))
        .collect()
}

/// Board points as OpenCV float points.
pub(crate) fn points3f(points: &[Point3<f64>]) -> Vector<Point3f> {
    points
        .iter()
        .map(|p| Point3f::new(p.x as f32, p.y as f32, p.z as f32))
        .collect()
}

/// OpenCV float points back to f64.
pub(crate) fn from_points2f(points: &Vector<Point2f>) -> Vec<Point2<f64>> {
    points
        .iter()
        .map(|p| Point2::new(p.x as f64, p.y as f64))
        .collect()
}

/// All values of a matrix as f64, row-major.
pub(crate) fn mat_values(mat: &Mat) -> Result<Vec<f64>> {
    let mut as_f64 = Mat::default();
    mat.convert_to_def(&mut as_f64, CV_64F)?;
    let cont = if as_f64.is_continuous() {
        as_f64
    } else {
        as_f64.try_clone()?
    };
    Ok(cont.reshape(1, 1)?.data_typed::<f64>()?.to_vec())
}

/// A 3x3 matrix as a `CV_64F` Mat.
pub(crate) fn mat3(m: &Matrix3<f64>) -> Result<Mat> {
    let rows: Vec<[f64; 3]> = (0..3).map(|r| [m[(r, 0)], m[(r, 1)], m[(r, 2)]]).collect();
    Ok(Mat::from_slice_2d(&rows)?)
}

/// A 3-vector as a 3x1 `CV_64F` Mat.
pub(crate) fn mat_vec3(v: &Vector3<f64>) -> Result<Mat> {
    Ok(Mat::from_slice_2d(&[[v.x], [v.y], [v.z]])?)
}

/// A pose from OpenCV's rotation (Rodrigues vector or 3x3 matrix) and translation.
pub(crate) fn pose_from_rt(r: &Mat, t: &Mat) -> Result<Pose> {
    let rv = mat_values(r)?;
    let rotation = match rv.len() {
        3 => Rotation3::new(Vector3::new(rv[0], rv[1], rv[2])),
        9 => {
            let m = Matrix3::from_row_slice(&rv);
            rdh_core::calibration::nearest_rotation(&m).ok_or_else(|| {
                CalibError::Numerical("OpenCV returned a matrix that is not a rotation".into())
            })?
        }
        n => {
            return Err(CalibError::Numerical(format!(
                "rotation with {n} values from OpenCV"
            )))
        }
    };
    let tv = mat_values(t)?;
    if tv.len() != 3 || rv.iter().chain(tv.iter()).any(|v| !v.is_finite()) {
        return Err(CalibError::Numerical(
            "OpenCV returned a non-finite or malformed pose".into(),
        ));
    }
    Ok(Pose::from_parts(
        Translation3::new(tv[0], tv[1], tv[2]),
        UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}

/// OpenCV's (rvec, tvec) of a pose.
pub(crate) fn rt_from_pose(pose: &Pose) -> Result<(Mat, Mat)> {
    let rv = pose.rotation.scaled_axis();
    Ok((mat_vec3(&rv)?, mat_vec3(&pose.translation.vector)?))
}

/// A camera from OpenCV's K and distortion coefficients (4, 5 or more values; the first five
/// are k1 k2 p1 p2 k3).
pub(crate) fn camera_from_mats(
    width: usize,
    height: usize,
    k: &Mat,
    dist: &Mat,
) -> Result<PinholeCamera> {
    let kv = mat_values(k)?;
    let dv = mat_values(dist)?;
    if kv.len() != 9 || kv.iter().chain(dv.iter()).any(|v| !v.is_finite()) {
        return Err(CalibError::Numerical(
            "OpenCV returned non-finite intrinsics".into(),
        ));
    }
    let mut d = [0.0; 5];
    for (slot, v) in d.iter_mut().zip(dv.iter()) {
        *slot = *v;
    }
    if dv.len() > 5 && dv[5..].iter().any(|v| *v != 0.0) {
        return Err(CalibError::Numerical(
            "OpenCV returned more than five distortion coefficients".into(),
        ));
    }
    Ok(PinholeCamera::new(
        width,
        height,
        [kv[0], kv[4], kv[2], kv[5]],
        Distortion::from_array(d),
    ))
}
