//! Absolute pose error, translation part: what `evo_ape tum reference estimate` reports with
//! its default pose relation.
//!
//! Model: after association ([`mod@crate::associate`]) and optional alignment of the estimate onto
//! the reference ([`crate::align`]), the error of pose `k` is the distance between the camera
//! centres, `|t_est,k - t_ref,k|` (metres). Orientation errors do not enter this metric. The
//! reference is never moved; the estimate is.

use crate::align::{align_trajectory, AlignMode, Alignment};
use crate::associate::{associate, AssociationOptions};
use crate::error::{EvalError, Result};
use crate::stats::ErrorStats;
use rdh_core::pose::Trajectory;
use serde::Serialize;

/// Settings of an APE evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ApeOptions {
    /// Timestamp association (evo `--t_max_diff`, `--t_offset`).
    pub association: AssociationOptions,
    /// Alignment of the estimate (evo `-a`, `-s`, `--align_origin`).
    pub align: AlignMode,
}

/// The error of one associated pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PoseError {
    /// The estimate's timestamp, seconds (evo plots errors over these).
    pub timestamp: f64,
    /// The associated reference timestamp, seconds.
    pub reference_timestamp: f64,
    /// Position error, metres.
    pub error: f64,
}

/// The result of an APE evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ApeResult {
    /// The alignment mode used.
    pub align: AlignMode,
    /// The association settings, `None` when the input was associated beforehand.
    pub association: Option<AssociationOptions>,
    /// Number of reference poses before association.
    pub num_reference_poses: usize,
    /// Number of estimate poses before association.
    pub num_estimate_poses: usize,
    /// Number of associated pose pairs (= number of errors).
    pub num_associated: usize,
    /// The transform applied to the estimate, `None` without alignment.
    pub alignment: Option<Alignment>,
    /// Statistics of the errors, metres.
    pub stats: ErrorStats,
    /// Per-pose errors in association order.
    pub errors: Vec<PoseError>,
    /// The associated reference poses (not serialised).
    #[serde(skip)]
    pub reference: Trajectory,
    /// The associated estimate poses after alignment (not serialised).
    #[serde(skip)]
    pub aligned_estimate: Trajectory,
}

/// APE of `estimate` against `reference`: associate by timestamp, align as asked, then the
/// position error of every associated pose.
pub fn ape(
    reference: &Trajectory,
    estimate: &Trajectory,
    options: &ApeOptions,
) -> Result<ApeResult> {
    let associated = associate(reference, estimate, &options.association)?;
    let mut result = ape_associated(&associated.first, &associated.second, options.align)?;
    result.association = Some(options.association);
    result.num_reference_poses = reference.len();
    result.num_estimate_poses = estimate.len();
    Ok(result)
}

/// APE of trajectories that already correspond pose by pose (same length, pose `k` of one
/// matching pose `k` of the other).
pub fn ape_associated(
    reference: &Trajectory,
    estimate: &Trajectory,
    align: AlignMode,
) -> Result<ApeResult> {
    if reference.is_empty() {
        return Err(EvalError::EmptyTrajectory("reference"));
    }
    if estimate.is_empty() {
        return Err(EvalError::EmptyTrajectory("estimate"));
    }
    let (aligned, alignment) = align_trajectory(estimate, reference, align)?;
    let errors: Vec<PoseError> = reference
        .poses
        .iter()
        .zip(&aligned.poses)
        .map(|(r, e)| PoseError {
            timestamp: e.timestamp,
            reference_timestamp: r.timestamp,
            error: (e.position() - r.position()).norm(),
        })
        .collect();
    let values: Vec<f64> = errors.iter().map(|e| e.error).collect();
    if values.iter().any(|v| !v.is_finite()) {
        return Err(EvalError::NonFinite("estimate or reference"));
    }
    Ok(ApeResult {
        align,
        association: None,
        num_reference_poses: reference.len(),
        num_estimate_poses: estimate.len(),
        num_associated: errors.len(),
        alignment,
        stats: ErrorStats::from_errors(&values)?,
        errors,
        reference: reference.clone(),
        aligned_estimate: aligned,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic on failure
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use rdh_core::pose::{Pose, StampedPose};

    fn trajectory(positions: &[[f64; 3]], rotations: &[[f64; 3]], t0: f64) -> Trajectory {
        Trajectory::new(
            positions
                .iter()
                .zip(rotations)
                .enumerate()
                .map(|(i, (p, r))| StampedPose {
                    timestamp: t0 + i as f64 * 0.1,
                    world_from_cam: Pose::new(Vector3::from(*p), Vector3::from(*r)),
                })
                .collect(),
        )
    }

    fn wiggle(n: usize) -> Trajectory {
        let p: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let f = i as f64;
                [f.sin(), 0.5 * (0.7 * f).cos(), 0.05 * f]
            })
            .collect();
        let r: Vec<[f64; 3]> = (0..n)
            .map(|i| [0.01 * i as f64, 0.2, -0.03 * i as f64])
            .collect();
        trajectory(&p, &r, 10.0)
    }

    #[test]
    fn a_rigid_transform_of_the_reference_has_zero_error_after_alignment() {
        let reference = wiggle(20);
        let moved = reference.transformed(&Pose::new(
            Vector3::new(4.0, -2.0, 1.0),
            Vector3::new(0.3, -0.9, 1.7),
        ));
        let options = ApeOptions {
            align: AlignMode::Se3,
            ..Default::default()
        };
        let r = ape(&reference, &moved, &options).unwrap();
        assert_eq!(r.num_associated, 20);
        assert!(r.stats.max <= 1e-9, "max {}", r.stats.max);
        assert!(r.stats.rmse <= 1e-9);
        // Sim(3) also finds scale 1.
        let r = ape(
            &reference,
            &moved,
            &ApeOptions {
                align: AlignMode::Sim3,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(r.stats.max <= 1e-9);
        assert!((r.alignment.unwrap().scale - 1.0).abs() < 1e-12);
        // A scaled copy needs Sim(3).
        let scaled = Trajectory::new(
            moved
                .poses
                .iter()
                .map(|p| {
                    let mut q = *p;
                    q.world_from_cam.translation.vector *= 2.5;
                    q
                })
                .collect(),
        );
        let r = ape(
            &reference,
            &scaled,
            &ApeOptions {
                align: AlignMode::Sim3,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(r.stats.max <= 1e-9);
        assert!((r.alignment.unwrap().scale - 0.4).abs() < 1e-12);
        let rigid = ape(
            &reference,
            &scaled,
            &ApeOptions {
                align: AlignMode::Se3,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(rigid.stats.rmse > 0.1);
    }

    #[test]
    fn a_constant_offset_gives_its_length_without_alignment() {
        let reference = wiggle(15);
        let d = Vector3::new(0.3, -0.4, 1.2); // |d| = 1.3
        let shifted = reference.transformed(&Pose::translation(d.x, d.y, d.z));
        let r = ape(&reference, &shifted, &ApeOptions::default()).unwrap();
        for e in &r.errors {
            assert!((e.error - 1.3).abs() < 1e-12);
        }
        assert!((r.stats.rmse - 1.3).abs() < 1e-12);
        assert!((r.stats.min - 1.3).abs() < 1e-12);
        assert!(r.stats.std < 1e-12);
        assert!(r.alignment.is_none());
        // Origin alignment removes a pure translation exactly.
        let r = ape(
            &reference,
            &shifted,
            &ApeOptions {
                align: AlignMode::Origin,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(r.stats.max < 1e-12);
    }

    #[test]
    fn hand_checked_four_poses() {
        // Reference camera centres on the x axis at 0, 1, 2, 3. Estimate centres:
        //   (0, 0, 0)     error 0
        //   (1.1, 0, 0)   error 0.1
        //   (2, 0.4, 0)   error 0.4
        //   (3.3, 0, 0.4) error sqrt(0.09 + 0.16) = 0.5
        // rmse = sqrt((0 + 0.01 + 0.16 + 0.25) / 4) = sqrt(0.105) = 0.324037...
        // mean = 1.0 / 4 = 0.25, median = (0.1 + 0.4) / 2 = 0.25, sse = 0.42,
        // std = sqrt((0.0625 + 0.0225 + 0.0225 + 0.0625) / 4) = sqrt(0.0425) = 0.206155...
        let zero = [[0.0; 3]; 4];
        let reference = trajectory(
            &[
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [2.0, 0.0, 0.0],
                [3.0, 0.0, 0.0],
            ],
            &zero,
            0.0,
        );
        let estimate = trajectory(
            &[
                [0.0, 0.0, 0.0],
                [1.1, 0.0, 0.0],
                [2.0, 0.4, 0.0],
                [3.3, 0.0, 0.4],
            ],
            &zero,
            0.0,
        );
        let r = ape(&reference, &estimate, &ApeOptions::default()).unwrap();
        let s = r.stats;
        assert_eq!(s.count, 4);
        assert!((s.rmse - 0.105f64.sqrt()).abs() < 1e-12);
        assert!((s.rmse - 0.324037).abs() < 1e-6);
        assert!((s.mean - 0.25).abs() < 1e-12);
        assert!((s.median - 0.25).abs() < 1e-12);
        assert!((s.sse - 0.42).abs() < 1e-12);
        assert!((s.std - 0.206155).abs() < 1e-6);
        assert_eq!(s.min, 0.0);
        assert!((s.max - 0.5).abs() < 1e-12);
        assert!((r.errors[2].error - 0.4).abs() < 1e-12);
        assert_eq!(r.errors[3].timestamp, 0.30000000000000004);
    }

    #[test]
    fn association_reduces_before_errors_and_results_serialise() {
        let reference = wiggle(10);
        // Estimate misses poses 3 and 4 and is 2 ms late.
        let estimate = Trajectory::new(
            reference
                .poses
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != 3 && *i != 4)
                .map(|(_, p)| StampedPose {
                    timestamp: p.timestamp + 0.002,
                    ..*p
                })
                .collect(),
        );
        let r = ape(&reference, &estimate, &ApeOptions::default()).unwrap();
        assert_eq!(
            (
                r.num_reference_poses,
                r.num_estimate_poses,
                r.num_associated
            ),
            (10, 8, 8)
        );
        assert!(r.stats.max < 1e-15);
        assert!((r.errors[3].timestamp - r.errors[3].reference_timestamp - 0.002).abs() < 1e-12);
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["align"], "none");
        assert_eq!(json["num_associated"], 8);
        assert_eq!(json["errors"].as_array().unwrap().len(), 8);
        assert!(json.get("reference").is_none());
    }
}
