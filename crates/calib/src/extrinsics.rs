//! Extrinsics between the reference camera (the depth/IR camera of a rig) and another camera.
//!
//! 1. **Per view, the paper's eq. 7–8.** With the board poses of one synchronous view,
//!    `p_in_ref = R_d p_in_board + t_d` and `p_in_x = R_x p_in_board + t_x`, the transform
//!    `x_from_ref` is `R = R_x R_d⁻¹`, `t = t_x − R t_d` ([`eq_7_8`]).
//! 2. **Corner order.** The board is 180°-symmetric, so the two cameras may number a view's
//!    corners in opposite orders; the eq. 7–8 estimate of that view is then off by a half turn
//!    about the board normal. [`resolve_flips`] compares each view's estimate and its flipped
//!    alternative with the other views' and keeps the alternative the views agree on.
//! 3. **Robust combination.** The per-view estimates are combined by a chordal L2 rotation
//!    mean and a translation mean over inliers; views whose rotation or translation is more than
//!    five times the median residual away are rejected (the threshold is kept between 1° and
//!    10°, and between 10 mm and 100 mm: single-view poses of a small board are noisy along the
//!    line of sight), iterating until the inlier set is stable
//!    ([`combine_robust`]). More than half of the views must be inliers.
//! 4. **Refinement.** OpenCV's `stereoCalibrate` with `CALIB_FIX_INTRINSIC |
//!    CALIB_USE_EXTRINSIC_GUESS` (OpenCV 4.6 has the flag, in the overload with per-view
//!    errors only: the plain overload rejects it; a test checks the guess is used) minimises the
//!    reprojection error of both cameras over the inlier views jointly in the extrinsics and
//!    the reference camera's per-view board poses, starting from step 3 ([`refine_pair`]).
//!    Intrinsics stay those of the per-camera calibration.

use crate::board::Board;
use crate::cv::{mat3, mat_values, mat_vec3, points2f, points3f, pose_from_rt};
use crate::error::{CalibError, Result};
use nalgebra::{Matrix3, Point2, Rotation3, UnitQuaternion, Vector3};
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Point3f, Size, TermCriteria, TermCriteria_Type, Vector};
use rdh_core::{PinholeCamera, Pose};

/// The paper's eq. 7–8: `x_from_ref` from the board poses of one synchronous view.
pub fn eq_7_8(ref_from_board: &Pose, x_from_board: &Pose) -> Pose {
    let r_d = ref_from_board.rotation.to_rotation_matrix();
    let r_x = x_from_board.rotation.to_rotation_matrix();
    let r = r_x * r_d.inverse();
    let t = x_from_board.translation.vector - r * ref_from_board.translation.vector;
    Pose::from_parts(t.into(), UnitQuaternion::from_rotation_matrix(&r))
}

/// The chordal L2 mean of rotations: the rotation nearest the sum of their matrices.
pub fn rotation_mean(rotations: &[UnitQuaternion<f64>]) -> Option<UnitQuaternion<f64>> {
    if rotations.is_empty() {
        return None;
    }
    let sum: Matrix3<f64> = rotations
        .iter()
        .map(|q| q.to_rotation_matrix().into_inner())
        .sum();
    let svd = sum.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut d = Matrix3::identity();
    if (u * v_t).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = Rotation3::from_matrix_unchecked(u * d * v_t);
    Some(UnitQuaternion::from_rotation_matrix(&r))
}

/// The robust combination of per-view extrinsics.
#[derive(Debug, Clone, PartialEq)]
pub struct Combined {
    /// The combined transform.
    pub pose: Pose,
    /// Per input view: kept as an inlier.
    pub inlier: Vec<bool>,
    /// Per input view: rotation away from the combined one, degrees.
    pub rotation_residual_deg: Vec<f64>,
    /// Per input view: translation away from the combined one, metres.
    pub translation_residual_m: Vec<f64>,
}

fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => 0.0,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// Views farther from the combination than this many times the median residual are outliers.
/// Single-view estimates differ in precision (oblique views are worse), so the factor is wide:
/// the rejection is for gross errors (a wrong detection); the refinement weighs the rest.
pub const OUTLIER_FACTOR: f64 = 5.0;
/// Smallest outlier threshold on rotation, degrees.
pub const ROTATION_FLOOR_DEG: f64 = 1.0;
/// Smallest outlier threshold on translation, metres.
pub const TRANSLATION_FLOOR_M: f64 = 0.010;

/// Largest outlier threshold on rotation, degrees: views farther away are always rejected.
pub const ROTATION_CAP_DEG: f64 = 10.0;
/// Largest outlier threshold on translation, metres.
pub const TRANSLATION_CAP_M: f64 = 0.1;

/// Combine per-view estimates of one transform, rejecting outliers (see the module doc).
/// More than half of the views must agree.
pub fn combine_robust(pair: &str, per_view: &[Pose]) -> Result<Combined> {
    if per_view.is_empty() {
        return Err(CalibError::Invalid(format!(
            "{pair}: no per-view extrinsics"
        )));
    }
    let n = per_view.len();
    // Start: the medoid rotation (least total angle to the others), the median translation.
    let medoid = (0..n)
        .min_by(|&a, &b| {
            let cost = |i: usize| -> f64 {
                per_view
                    .iter()
                    .map(|p| p.rotation.angle_to(&per_view[i].rotation))
                    .sum()
            };
            cost(a).total_cmp(&cost(b))
        })
        .unwrap_or(0);
    let mut rotation = per_view[medoid].rotation;
    let component = |k: usize| {
        median(
            &per_view
                .iter()
                .map(|p| p.translation.vector[k])
                .collect::<Vec<_>>(),
        )
    };
    let mut translation = Vector3::new(component(0), component(1), component(2));
    let mut inlier = vec![true; n];
    for _ in 0..10 {
        let (rot_res, trans_res) = residuals(per_view, &rotation, &translation);
        let rot_thr =
            (OUTLIER_FACTOR * median(&rot_res)).clamp(ROTATION_FLOOR_DEG, ROTATION_CAP_DEG);
        let trans_thr =
            (OUTLIER_FACTOR * median(&trans_res)).clamp(TRANSLATION_FLOOR_M, TRANSLATION_CAP_M);
        let next: Vec<bool> = (0..n)
            .map(|i| rot_res[i] <= rot_thr && trans_res[i] <= trans_thr)
            .collect();
        let kept: Vec<&Pose> = per_view
            .iter()
            .zip(&next)
            .filter(|(_, k)| **k)
            .map(|(p, _)| p)
            .collect();
        if kept.is_empty() {
            inlier = next;
            break;
        }
        let rotations: Vec<_> = kept.iter().map(|p| p.rotation).collect();
        rotation = rotation_mean(&rotations)
            .ok_or_else(|| CalibError::Numerical(format!("{pair}: rotation mean failed")))?;
        translation = kept
            .iter()
            .map(|p| p.translation.vector)
            .sum::<Vector3<f64>>()
            / kept.len() as f64;
        let stable = next == inlier;
        inlier = next;
        if stable {
            break;
        }
    }
    let (rot_res, trans_res) = residuals(per_view, &rotation, &translation);
    let kept = inlier.iter().filter(|k| **k).count();
    if 2 * kept <= n && n > 1 {
        return Err(CalibError::InconsistentExtrinsics {
            pair: pair.to_string(),
            message: format!(
                "only {kept} of {n} views agree (median residuals {:.2}° and {:.1} mm)",
                median(&rot_res),
                1000.0 * median(&trans_res)
            ),
        });
    }
    Ok(Combined {
        pose: Pose::from_parts(translation.into(), rotation),
        inlier,
        rotation_residual_deg: rot_res,
        translation_residual_m: trans_res,
    })
}

/// Each view's rotation residual (degrees) and translation residual (metres) to an estimate.
fn residuals(
    per_view: &[Pose],
    rotation: &UnitQuaternion<f64>,
    translation: &Vector3<f64>,
) -> (Vec<f64>, Vec<f64>) {
    per_view
        .iter()
        .map(|p| {
            (
                p.rotation.angle_to(rotation).to_degrees(),
                (p.translation.vector - translation).norm(),
            )
        })
        .unzip()
}

/// Two rotations agree for [`resolve_flips`] when they are this close, degrees.
pub const FLIP_AGREEMENT_DEG: f64 = 5.0;

/// Decide, per view, whether camera x's corner order must be reversed to match the reference
/// camera's. `ref_from_board[v]` and `x_from_board[v]` are the views' board poses (each from
/// its own camera's calibration). Each view offers two eq. 7–8 estimates, with x's order as
/// is and reversed; the estimate that most views' estimates agree with (within
/// [`FLIP_AGREEMENT_DEG`]) wins, ties going to the smaller rotation (rig cameras look the same
/// way), and every view then takes its alternative nearer the winner.
pub fn resolve_flips(board: &Board, ref_from_board: &[Pose], x_from_board: &[Pose]) -> Vec<bool> {
    let flip = board.flip();
    let candidates: Vec<[Pose; 2]> = ref_from_board
        .iter()
        .zip(x_from_board)
        .map(|(d, x)| [eq_7_8(d, x), eq_7_8(d, &(x * flip))])
        .collect();
    let agree =
        |a: &Pose, b: &Pose| a.rotation.angle_to(&b.rotation).to_degrees() < FLIP_AGREEMENT_DEG;
    let mut best: Option<(usize, f64, Pose)> = None;
    for c in candidates.iter().flatten() {
        let support = candidates
            .iter()
            .filter(|pair| pair.iter().any(|o| agree(c, o)))
            .count();
        let angle = c.rotation.angle();
        let better = match &best {
            None => true,
            Some((s, a, _)) => support > *s || (support == *s && angle < *a - 1e-9),
        };
        if better {
            best = Some((support, angle, *c));
        }
    }
    let Some((_, _, seed)) = best else {
        return Vec::new();
    };
    candidates
        .iter()
        .map(|[as_is, flipped]| {
            flipped.rotation.angle_to(&seed.rotation) < as_is.rotation.angle_to(&seed.rotation)
        })
        .collect()
}

/// The result of the joint refinement of one camera pair.
#[derive(Debug, Clone, PartialEq)]
pub struct Refined {
    /// `x_from_ref` after refinement.
    pub pose: Pose,
    /// RMS reprojection error over both cameras and all views used, pixels.
    pub rms: f64,
    /// Per view used: RMS reprojection error in the reference camera and in camera x, pixels.
    pub per_view_rms: Vec<[f64; 2]>,
}

/// Refine `x_from_ref` by minimising the reprojection error in both cameras over the views
/// (OpenCV's `stereoCalibrate`, intrinsics fixed, starting from `guess`).
pub fn refine_pair(
    board: &Board,
    reference: &PinholeCamera,
    x: &PinholeCamera,
    ref_corners: &[&[Point2<f64>]],
    x_corners: &[&[Point2<f64>]],
    guess: &Pose,
) -> Result<Refined> {
    if ref_corners.len() != x_corners.len() || ref_corners.is_empty() {
        return Err(CalibError::Invalid(
            "refine_pair needs the same, non-zero number of views for both cameras".into(),
        ));
    }
    let object = points3f(&board.object_points());
    let object_points: Vector<Vector<Point3f>> =
        ref_corners.iter().map(|_| object.clone()).collect();
    let p1: Vector<Vector<Point2f>> = ref_corners.iter().map(|v| points2f(v)).collect();
    let p2: Vector<Vector<Point2f>> = x_corners.iter().map(|v| points2f(v)).collect();
    let (mut k1, mut d1) = (reference.k_mat()?, reference.distortion_mat()?);
    let (mut k2, mut d2) = (x.k_mat()?, x.distortion_mat()?);
    let mut r = mat3(&guess.rotation.to_rotation_matrix().into_inner())?;
    let mut t = mat_vec3(&guess.translation.vector)?;
    let (mut e, mut f, mut per_view) = (Mat::default(), Mat::default(), Mat::default());
    let criteria = TermCriteria::new(
        TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
        30,
        1e-6,
    )?;
    let rms = calib3d::stereo_calibrate_extended(
        &object_points,
        &p1,
        &p2,
        &mut k1,
        &mut d1,
        &mut k2,
        &mut d2,
        Size::new(reference.width as i32, reference.height as i32),
        &mut r,
        &mut t,
        &mut e,
        &mut f,
        &mut per_view,
        calib3d::CALIB_FIX_INTRINSIC | calib3d::CALIB_USE_EXTRINSIC_GUESS,
        criteria,
    )?;
    if !rms.is_finite() {
        return Err(CalibError::Numerical(
            "stereoCalibrate did not converge".into(),
        ));
    }
    let pose = pose_from_rt(&r, &t)?;
    let errs = mat_values(&per_view)?;
    let per_view_rms = errs
        .chunks(2)
        .map(|c| [c[0], c.get(1).copied().unwrap_or(0.0)])
        .collect();
    Ok(Refined {
        pose,
        rms,
        per_view_rms,
    })
}

/// Angle between two rotations, degrees.
pub fn rotation_difference_deg(a: &Pose, b: &Pose) -> f64 {
    a.rotation.angle_to(&b.rotation).to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Translation3};

    fn pose(t: [f64; 3], rpy: [f64; 3]) -> Pose {
        Pose::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        )
    }

    #[test]
    fn eq_7_8_is_exact_on_noise_free_poses() {
        let x_from_ref = pose([-0.0527, 0.0060, -0.0231], [0.0366, -0.0042, 0.001]);
        for (i, ref_from_board) in [
            pose([0.1, -0.05, 0.9], [0.3, -0.2, 0.1]),
            pose([-0.2, 0.1, 1.4], [-0.1, 0.4, -0.3]),
        ]
        .iter()
        .enumerate()
        {
            let x_from_board = x_from_ref * ref_from_board;
            let est = eq_7_8(ref_from_board, &x_from_board);
            assert!(
                (est.translation.vector - x_from_ref.translation.vector).norm() < 1e-14,
                "view {i}"
            );
            assert!(est.rotation.angle_to(&x_from_ref.rotation) < 1e-14);
            // Same as the isometry algebra T_x T_d^-1, and it maps points consistently.
            let alg = x_from_board * ref_from_board.inverse();
            assert!((alg.translation.vector - est.translation.vector).norm() < 1e-14);
            let p = Point3::new(0.03, 0.06, 0.0);
            assert!((est * (ref_from_board * p) - x_from_board * p).norm() < 1e-14);
        }
    }

    #[test]
    fn robust_combination_rejects_outliers_and_is_exact_without_noise() {
        let truth = pose([0.1023, -0.1228, 0.0175], [0.0077, 0.0068, 0.0062]);
        let mut views = vec![truth; 7];
        let exact = combine_robust("test", &views).unwrap();
        assert!((exact.pose.translation.vector - truth.translation.vector).norm() < 1e-15);
        assert!(exact.pose.rotation.angle_to(&truth.rotation) < 1e-12);
        assert!(exact.inlier.iter().all(|k| *k));
        // Small noise on all, two gross outliers.
        for (i, v) in views.iter_mut().enumerate() {
            let e = 1e-3 * ((i as f64) - 3.0);
            *v = pose([e, -e, 0.5 * e], [0.5 * e, e, -e]) * *v;
        }
        views[2] = pose([0.03, 0.0, 0.0], [0.0, 0.0, 0.0]) * views[2];
        views[5] = pose([0.0, 0.0, 0.0], [0.0, 0.1, 0.0]) * views[5];
        let c = combine_robust("test", &views).unwrap();
        assert_eq!(c.inlier, vec![true, true, false, true, true, false, true]);
        assert!((c.pose.translation.vector - truth.translation.vector).norm() < 2e-3);
        assert!(c.pose.rotation.angle_to(&truth.rotation).to_degrees() < 0.2);
        // Views that all disagree are an error naming the pair.
        let scattered: Vec<Pose> = (0..4)
            .map(|i| pose([0.1 * i as f64, 0.0, 0.0], [0.0, 0.3 * i as f64, 0.0]))
            .collect();
        let e = combine_robust("ir->rgb", &scattered)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("ir->rgb: the per-view extrinsics disagree"),
            "{e}"
        );
    }

    #[test]
    fn rotation_mean_of_symmetric_pair_is_the_middle() {
        let a = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.2);
        let b = UnitQuaternion::from_euler_angles(0.0, 0.0, -0.2);
        let m = rotation_mean(&[a, b]).unwrap();
        assert!(m.angle() < 1e-12);
        assert!(rotation_mean(&[]).is_none());
    }

    #[test]
    fn flipped_views_are_found_by_geometry() {
        let board = Board::paper();
        let x_from_ref = pose([-0.0527, 0.0060, -0.0231], [0.0366, -0.0042, 0.001]);
        let refs: Vec<Pose> = (0..6)
            .map(|i| {
                let a = i as f64;
                pose(
                    [-0.08 + 0.02 * a, -0.04, 0.8 + 0.05 * a],
                    [0.3 * (a - 2.5) / 2.5, 0.25 * ((a * 1.7).sin()), 0.1 * a],
                )
            })
            .collect();
        let flipped = [false, true, false, false, true, true];
        let xs: Vec<Pose> = refs
            .iter()
            .zip(flipped)
            .map(|(d, f)| {
                let x = x_from_ref * d;
                if f {
                    x * board.flip()
                } else {
                    x
                }
            })
            .collect();
        assert_eq!(resolve_flips(&board, &refs, &xs), flipped.to_vec());
        // All views flipped: still resolved, the flipped estimates disagree among themselves.
        let all: Vec<Pose> = refs.iter().map(|d| x_from_ref * d * board.flip()).collect();
        assert_eq!(resolve_flips(&board, &refs, &all), vec![true; 6]);
        // A degenerate set (all boards parallel) falls back on the smaller rotation.
        let parallel: Vec<Pose> = (0..4)
            .map(|i| pose([0.02 * i as f64, 0.0, 1.0], [0.0, 0.0, 0.0]))
            .collect();
        let xs: Vec<Pose> = parallel
            .iter()
            .map(|d| x_from_ref * d * board.flip())
            .collect();
        assert_eq!(resolve_flips(&board, &parallel, &xs), vec![true; 4]);
    }

    /// OpenCV 4.6's stereoCalibrate (the overload with per-view errors, whose R and T are
    /// input-output; the other overload rejects the flag) starts from R, T when
    /// CALIB_USE_EXTRINSIC_GUESS is set:
    /// after a single iteration from a far-off guess it is still far off, while without the
    /// flag it starts from its own per-view median and is already at the truth.
    #[test]
    fn opencv_honours_the_extrinsic_guess() {
        use crate::synthetic::{generate, SimOptions, SimRig};
        let rig = SimRig::paper();
        let board = Board::paper();
        let set = generate(
            &rig,
            &board,
            &SimOptions {
                views: 24,
                noise_px: 0.0,
                flip_probability: 0.0,
                ..Default::default()
            },
        );
        let obs = &set.observations;
        let shared: Vec<usize> = (0..24)
            .filter(|&v| {
                [0, 1]
                    .iter()
                    .all(|&c| matches!(obs[c].views[v], crate::pipeline::Observation::Found(_)))
            })
            .collect();
        assert!(shared.len() >= 5);
        let corners = |c: usize| -> Vector<Vector<Point2f>> {
            shared
                .iter()
                .map(|&v| match &obs[c].views[v] {
                    crate::pipeline::Observation::Found(d) => points2f(&d.corners),
                    _ => Vector::new(),
                })
                .collect()
        };
        // The canonical order agrees between these two near-parallel cameras.
        let (p1, p2) = (corners(0), corners(1));
        let object = points3f(&board.object_points());
        let object_points: Vector<Vector<Point3f>> =
            shared.iter().map(|_| object.clone()).collect();
        let truth = rig.from_reference[1];
        let far = pose([0.3, 0.0, 0.0], [0.0, 0.5, 0.0]) * truth;
        let one_iteration = |flags: i32| -> Pose {
            let (mut k1, mut d1) = (
                rig.cameras[0].k_mat().unwrap(),
                rig.cameras[0].distortion_mat().unwrap(),
            );
            let (mut k2, mut d2) = (
                rig.cameras[1].k_mat().unwrap(),
                rig.cameras[1].distortion_mat().unwrap(),
            );
            let mut r = mat3(&far.rotation.to_rotation_matrix().into_inner()).unwrap();
            let mut t = mat_vec3(&far.translation.vector).unwrap();
            let (mut e, mut f, mut per_view) = (Mat::default(), Mat::default(), Mat::default());
            let criteria = TermCriteria::new(TermCriteria_Type::COUNT as i32, 1, 0.0).unwrap();
            calib3d::stereo_calibrate_extended(
                &object_points,
                &p1,
                &p2,
                &mut k1,
                &mut d1,
                &mut k2,
                &mut d2,
                Size::new(512, 424),
                &mut r,
                &mut t,
                &mut e,
                &mut f,
                &mut per_view,
                flags,
                criteria,
            )
            .unwrap();
            pose_from_rt(&r, &t).unwrap()
        };
        let with_guess =
            one_iteration(calib3d::CALIB_FIX_INTRINSIC | calib3d::CALIB_USE_EXTRINSIC_GUESS);
        let without = one_iteration(calib3d::CALIB_FIX_INTRINSIC);
        let off = |p: &Pose| (p.translation.vector - truth.translation.vector).norm();
        assert!(
            off(&with_guess) > 0.1,
            "guess ignored: {}",
            off(&with_guess)
        );
        assert!(off(&without) < 1e-3, "{}", off(&without));
    }
}
