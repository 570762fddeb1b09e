//! Trajectory alignment: Umeyama's least-squares SE(3) / Sim(3) fit of corresponding points,
//! as evo's `geometry.umeyama_alignment`, and the ways evo moves an estimate onto a reference
//! (`-a`, `-a -s`, `-s`, `--align_origin`).
//!
//! Model (Umeyama, PAMI 1991): given corresponding points `x_i` (estimate) and `y_i`
//! (reference), find rotation `R`, translation `t` and, for Sim(3), scale `c` minimising
//! `sum |y_i - (c R x_i + t)|^2`. With `Σ = 1/n sum (y_i - ȳ)(x_i - x̄)^T = U D V^T`:
//! `R = U S V^T` where `S = diag(1, 1, -1)` when `det(U) det(V) < 0` (so `R` is a rotation, not
//! a reflection) and the identity otherwise; `c = trace(D S) / σ_x²` with
//! `σ_x² = 1/n sum |x_i - x̄|²` (1 without scale correction); `t = ȳ - c R x̄`.
//!
//! Assumptions: only positions are used (orientations do not enter the fit). The fit needs at
//! least 3 points that are not all identical or collinear (cross-covariance of rank >= 2);
//! otherwise the rotation is undetermined and this module returns
//! [`EvalError::DegenerateAlignment`] rather than an arbitrary or NaN answer. evo tests the
//! rank against machine epsilon only; here a singular value also has to exceed `1e-10` times
//! the largest one, so exactly collinear points (whose second singular value is rounding
//! noise) are rejected too.

use crate::error::{EvalError, Result};
use nalgebra::{Matrix3, Matrix4, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rdh_core::pose::{Pose, StampedPose, Trajectory};
use serde::Serialize;

/// Relative rank threshold on the singular values of the cross-covariance.
const RELATIVE_RANK_TOLERANCE: f64 = 1e-10;

/// How an estimate is moved onto the reference before errors are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AlignMode {
    /// Errors in the frames as given (evo's default).
    #[default]
    None,
    /// Umeyama rigid alignment, SE(3) (evo `-a`).
    Se3,
    /// Umeyama similarity alignment, Sim(3) (evo `-a -s`).
    Sim3,
    /// Scale correction only: the Sim(3) fit's scale is applied, its rotation and translation
    /// are not (evo `-s` without `-a`).
    ScaleOnly,
    /// The estimate's first pose is moved onto the reference's first pose (evo
    /// `--align_origin`).
    Origin,
}

/// A similarity transform `p ↦ scale · rotation · p + translation` that moves the estimate's
/// world frame onto the reference's. Scale is 1 for rigid alignments.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(into = "AlignmentJson")]
pub struct Alignment {
    /// Rotation part.
    pub rotation: Rotation3<f64>,
    /// Translation part, metres.
    pub translation: Vector3<f64>,
    /// Scale factor (1 for SE(3)).
    pub scale: f64,
}

/// The serialised form of [`Alignment`]: row-major rotation matrix, translation, scale.
#[derive(Serialize)]
struct AlignmentJson {
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
    scale: f64,
}

impl From<Alignment> for AlignmentJson {
    fn from(a: Alignment) -> Self {
        let r = a.rotation.matrix();
        AlignmentJson {
            rotation: [
                [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
                [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
                [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
            ],
            translation: [a.translation.x, a.translation.y, a.translation.z],
            scale: a.scale,
        }
    }
}

impl Alignment {
    /// The identity transform.
    pub fn identity() -> Self {
        Alignment {
            rotation: Rotation3::identity(),
            translation: Vector3::zeros(),
            scale: 1.0,
        }
    }

    /// A rigid transform (scale 1) from a pose.
    pub fn from_pose(pose: &Pose) -> Self {
        Alignment {
            rotation: pose.rotation.to_rotation_matrix(),
            translation: pose.translation.vector,
            scale: 1.0,
        }
    }

    /// The 4x4 matrix `[s R, t; 0, 1]` (evo's `alignment_transformation_sim3`).
    pub fn matrix(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(self.rotation.matrix() * self.scale));
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }

    /// Transform a point: `s R p + t`.
    pub fn transform_point(&self, p: &Point3<f64>) -> Point3<f64> {
        Point3::from(self.rotation * (p.coords * self.scale) + self.translation)
    }

    /// Transform a camera-to-world pose into the new world frame. As evo does, the scale only
    /// acts on the camera position, so the result stays a rigid pose:
    /// `R' = R_a R`, `t' = s R_a t + t_a`.
    pub fn transform_pose(&self, pose: &Pose) -> Pose {
        let rotation = UnitQuaternion::from_rotation_matrix(&self.rotation) * pose.rotation;
        let position = self.transform_point(&Point3::from(pose.translation.vector));
        Pose::from_parts(Translation3::from(position.coords), rotation)
    }

    /// Every pose of a trajectory transformed with [`Alignment::transform_pose`].
    pub fn transform_trajectory(&self, trajectory: &Trajectory) -> Trajectory {
        Trajectory::new(
            trajectory
                .poses
                .iter()
                .map(|p| StampedPose {
                    timestamp: p.timestamp,
                    world_from_cam: self.transform_pose(&p.world_from_cam),
                })
                .collect(),
        )
    }
}

/// Umeyama alignment of corresponding points: the transform that maps `x` (e.g. estimate
/// positions) onto `y` (reference positions) in the least-squares sense, with scale when
/// `with_scale` (Sim(3)) or scale 1 (SE(3)). See the module doc for the equations and the
/// degenerate cases, which are errors.
pub fn umeyama(x: &[Point3<f64>], y: &[Point3<f64>], with_scale: bool) -> Result<Alignment> {
    if x.len() != y.len() {
        return Err(EvalError::LengthMismatch(x.len(), y.len()));
    }
    let n = x.len();
    if n < 3 {
        return Err(EvalError::DegenerateAlignment(format!(
            "needs at least 3 corresponding points, got {n}"
        )));
    }
    let finite = |p: &Point3<f64>| p.coords.iter().all(|v| v.is_finite());
    if !x.iter().all(finite) || !y.iter().all(finite) {
        return Err(EvalError::DegenerateAlignment(
            "a point is not finite".to_string(),
        ));
    }
    let inv_n = 1.0 / n as f64;
    let mean_x = x.iter().fold(Vector3::zeros(), |s, p| s + p.coords) * inv_n;
    let mean_y = y.iter().fold(Vector3::zeros(), |s, p| s + p.coords) * inv_n;
    let sigma_x = x
        .iter()
        .map(|p| (p.coords - mean_x).norm_squared())
        .sum::<f64>()
        * inv_n;
    let cov = x.iter().zip(y).fold(Matrix3::zeros(), |s, (px, py)| {
        s + (py.coords - mean_y) * (px.coords - mean_x).transpose()
    }) * inv_n;

    let svd = cov.svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return Err(EvalError::DegenerateAlignment(
            "SVD of the cross-covariance failed".to_string(),
        ));
    };
    let d = svd.singular_values;
    let threshold = f64::EPSILON.max(RELATIVE_RANK_TOLERANCE * d.max());
    let rank = d.iter().filter(|&&v| v > threshold).count();
    if rank < 2 {
        return Err(EvalError::DegenerateAlignment(format!(
            "the points are identical or collinear (cross-covariance rank {rank} < 2)"
        )));
    }

    // S = diag(1, 1, -1) on the smallest singular value when U V^T would be a reflection.
    let mut s = Vector3::repeat(1.0);
    if u.determinant() * v_t.determinant() < 0.0 {
        s[d.imin()] = -1.0;
    }
    let r = u * Matrix3::from_diagonal(&s) * v_t;
    let scale = if with_scale {
        d.component_mul(&s).sum() / sigma_x
    } else {
        1.0
    };
    let translation = mean_y - r * mean_x * scale;
    Ok(Alignment {
        rotation: Rotation3::from_matrix_unchecked(r),
        translation,
        scale,
    })
}

/// Move `estimate` onto `reference` (associated pose by pose) as evo does for `mode`, and
/// return the moved estimate with the transform that was applied (`None` for
/// [`AlignMode::None`]).
pub fn align_trajectory(
    estimate: &Trajectory,
    reference: &Trajectory,
    mode: AlignMode,
) -> Result<(Trajectory, Option<Alignment>)> {
    if estimate.len() != reference.len() {
        return Err(EvalError::LengthMismatch(reference.len(), estimate.len()));
    }
    let alignment = match mode {
        AlignMode::None => return Ok((estimate.clone(), None)),
        AlignMode::Se3 | AlignMode::Sim3 => umeyama(
            &estimate.positions(),
            &reference.positions(),
            mode == AlignMode::Sim3,
        )?,
        AlignMode::ScaleOnly => {
            let fit = umeyama(&estimate.positions(), &reference.positions(), true)?;
            Alignment {
                scale: fit.scale,
                ..Alignment::identity()
            }
        }
        AlignMode::Origin => {
            let (Some(e0), Some(r0)) = (estimate.poses.first(), reference.poses.first()) else {
                return Err(EvalError::EmptyTrajectory("estimate"));
            };
            Alignment::from_pose(&(r0.world_from_cam * e0.world_from_cam.inverse()))
        }
    };
    Ok((alignment.transform_trajectory(estimate), Some(alignment)))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic on failure
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn cloud() -> Vec<Point3<f64>> {
        // A deterministic, non-planar cloud.
        (0..12)
            .map(|i| {
                let f = i as f64;
                Point3::new(
                    (0.7 * f).sin() * 2.0,
                    (1.3 * f).cos() - 0.2 * f,
                    0.1 * f * f - 0.5,
                )
            })
            .collect()
    }

    fn known_rotation() -> Rotation3<f64> {
        Rotation3::from_scaled_axis(Vector3::new(0.4, -1.1, 0.7))
    }

    #[test]
    fn recovers_a_known_rigid_transform() {
        let x = cloud();
        let r = known_rotation();
        let t = Vector3::new(1.5, -2.0, 0.25);
        let y: Vec<_> = x.iter().map(|p| r * p + t).collect();
        let a = umeyama(&x, &y, false).unwrap();
        assert_relative_eq!(a.rotation.matrix(), r.matrix(), epsilon = 1e-12);
        assert_relative_eq!(a.translation, t, epsilon = 1e-12);
        assert_eq!(a.scale, 1.0);
        for (px, py) in x.iter().zip(&y) {
            assert!((a.transform_point(px) - py).norm() < 1e-12);
        }
    }

    #[test]
    fn recovers_a_known_similarity() {
        let x = cloud();
        let r = known_rotation();
        let t = Vector3::new(-0.3, 0.8, 4.0);
        let s = 0.37;
        let y: Vec<_> = x
            .iter()
            .map(|p| r * (p.coords * s) + t)
            .map(Point3::from)
            .collect();
        let a = umeyama(&x, &y, true).unwrap();
        assert_relative_eq!(a.scale, s, epsilon = 1e-12);
        assert_relative_eq!(a.rotation.matrix(), r.matrix(), epsilon = 1e-12);
        assert_relative_eq!(a.translation, t, epsilon = 1e-12);
        // Without scale correction the rotation is still right, the scale stays 1.
        let rigid = umeyama(&x, &y, false).unwrap();
        assert_eq!(rigid.scale, 1.0);
        assert_relative_eq!(rigid.rotation.matrix(), r.matrix(), epsilon = 1e-12);
    }

    #[test]
    fn a_mirrored_cloud_gives_a_rotation_not_a_reflection() {
        // y = mirror(x): the unconstrained orthogonal optimum is a reflection (det -1); the
        // sign correction must return a proper rotation.
        let x = cloud();
        let y: Vec<_> = x.iter().map(|p| Point3::new(p.x, p.y, -p.z)).collect();
        let a = umeyama(&x, &y, true).unwrap();
        assert_relative_eq!(a.rotation.matrix().determinant(), 1.0, epsilon = 1e-12);
        assert!(a.scale.is_finite() && a.scale > 0.0);
    }

    #[test]
    fn planar_points_are_fine() {
        let x: Vec<_> = [(0.0, 0.0), (1.0, 0.0), (0.0, 2.0), (1.0, 1.0)]
            .iter()
            .map(|&(a, b)| Point3::new(a, b, 0.0))
            .collect();
        let r = known_rotation();
        let y: Vec<_> = x.iter().map(|p| r * p).collect();
        let a = umeyama(&x, &y, false).unwrap();
        assert_relative_eq!(a.rotation.matrix(), r.matrix(), epsilon = 1e-12);
    }

    #[test]
    fn degenerate_inputs_are_errors() {
        let p = |x: f64, y: f64, z: f64| Point3::new(x, y, z);
        let two = [p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0)];
        assert!(matches!(
            umeyama(&two, &two, false),
            Err(EvalError::DegenerateAlignment(_))
        ));
        let same = [p(1.0, 2.0, 3.0); 5];
        assert!(matches!(
            umeyama(&same, &same, true),
            Err(EvalError::DegenerateAlignment(_))
        ));
        let line: Vec<_> = (0..6)
            .map(|i| p(0.3 * i as f64, 0.1 * i as f64, -0.2 * i as f64))
            .collect();
        let moved: Vec<_> = line.iter().map(|q| known_rotation() * q).collect();
        assert!(matches!(
            umeyama(&line, &moved, false),
            Err(EvalError::DegenerateAlignment(_))
        ));
        let mut nan = cloud();
        nan[3].x = f64::NAN;
        assert!(matches!(
            umeyama(&nan, &cloud(), false),
            Err(EvalError::DegenerateAlignment(_))
        ));
        assert!(matches!(
            umeyama(&cloud()[..5], &cloud()[..4], false),
            Err(EvalError::LengthMismatch(5, 4))
        ));
    }

    #[test]
    fn origin_alignment_moves_the_first_pose_onto_the_reference() {
        let poses = |offset: &Pose| {
            Trajectory::new(
                (0..4)
                    .map(|i| StampedPose {
                        timestamp: i as f64,
                        world_from_cam: offset
                            * Pose::new(
                                Vector3::new(i as f64, 0.5 * i as f64, 0.0),
                                Vector3::new(0.0, 0.1 * i as f64, 0.2),
                            ),
                    })
                    .collect(),
            )
        };
        let reference = poses(&Pose::identity());
        let offset = Pose::new(Vector3::new(3.0, -1.0, 2.0), Vector3::new(0.5, 0.2, -0.3));
        let estimate = poses(&offset);
        let (moved, a) = align_trajectory(&estimate, &reference, AlignMode::Origin).unwrap();
        let a = a.unwrap();
        assert_eq!(a.scale, 1.0);
        for (m, r) in moved.poses.iter().zip(&reference.poses) {
            assert!((m.position() - r.position()).norm() < 1e-12);
            assert!(
                m.world_from_cam
                    .rotation
                    .angle_to(&r.world_from_cam.rotation)
                    < 1e-12
            );
        }
    }

    #[test]
    fn alignment_matrix_and_serialisation() {
        let a = Alignment {
            rotation: known_rotation(),
            translation: Vector3::new(1.0, 2.0, 3.0),
            scale: 2.0,
        };
        let m = a.matrix();
        let p = Point3::new(0.3, -0.4, 0.5);
        let h = m * p.to_homogeneous();
        assert_relative_eq!(
            Point3::from_homogeneous(h).unwrap(),
            a.transform_point(&p),
            epsilon = 1e-12
        );
        let json = serde_json::to_value(a).unwrap();
        assert_eq!(json["scale"], 2.0);
        assert_eq!(json["translation"][2], 3.0);
        assert_relative_eq!(
            json["rotation"][0][1].as_f64().unwrap(),
            m[(0, 1)] / 2.0,
            epsilon = 1e-15
        );
    }
}
