//! Trajectory-versus-trajectory comparison: the paper's "max and RMS position difference"
//! between an rdhslam trajectory and a plain ORB-SLAM2 trajectory of the same sequence.
//!
//! Model: this is the APE machinery ([`mod@crate::ape`]) with the first trajectory in the role of
//! the reference: poses are associated by timestamp, the second trajectory is optionally
//! aligned onto the first, and the position difference of every associated pose is
//! summarised by its maximum, RMS and mean. Neither trajectory has to be ground truth.
//! With a Sim(3) alignment the comparison is not symmetric (the second is scaled onto the
//! first); without alignment, or with SE(3), swapping the two gives the same numbers.

use crate::align::{AlignMode, Alignment};
use crate::ape::{ape, ApeOptions, PoseError};
use crate::associate::AssociationOptions;
use crate::error::Result;
use crate::stats::ErrorStats;
use rdh_core::pose::Trajectory;
use serde::Serialize;

/// Settings of a comparison.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct CompareOptions {
    /// Timestamp association; the offset applies to the second trajectory's stamps.
    pub association: AssociationOptions,
    /// Alignment of the second trajectory onto the first.
    pub align: AlignMode,
}

/// The position difference between two trajectories.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// The settings used.
    pub options: CompareOptions,
    /// Number of poses of the first trajectory.
    pub num_first_poses: usize,
    /// Number of poses of the second trajectory.
    pub num_second_poses: usize,
    /// Number of associated poses.
    pub num_associated: usize,
    /// Path length of the first trajectory over the associated poses, metres.
    pub first_path_length: f64,
    /// Path length of the second trajectory over the associated poses (after alignment),
    /// metres.
    pub second_path_length: f64,
    /// Largest position difference, metres.
    pub max: f64,
    /// Root mean square position difference, metres.
    pub rms: f64,
    /// Mean position difference, metres.
    pub mean: f64,
    /// All statistics of the differences.
    pub stats: ErrorStats,
    /// The transform applied to the second trajectory, `None` without alignment.
    pub alignment: Option<Alignment>,
    /// Per-pose differences (`timestamp` is the second trajectory's,
    /// `reference_timestamp` the first's).
    pub differences: Vec<PoseError>,
}

/// Compare `first` (e.g. rdhslam) with `second` (e.g. plain ORB-SLAM2).
pub fn compare_trajectories(
    first: &Trajectory,
    second: &Trajectory,
    options: &CompareOptions,
) -> Result<Comparison> {
    let ape_options = ApeOptions {
        association: options.association,
        align: options.align,
    };
    let r = ape(first, second, &ape_options)?;
    Ok(Comparison {
        options: *options,
        num_first_poses: r.num_reference_poses,
        num_second_poses: r.num_estimate_poses,
        num_associated: r.num_associated,
        first_path_length: r.reference.path_length(),
        second_path_length: r.aligned_estimate.path_length(),
        max: r.stats.max,
        rms: r.stats.rmse,
        mean: r.stats.mean,
        stats: r.stats,
        alignment: r.alignment,
        differences: r.errors,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic on failure
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use rdh_core::pose::{Pose, StampedPose};

    fn path(f: impl Fn(f64) -> Vector3<f64>, n: usize, dt: f64) -> Trajectory {
        Trajectory::new(
            (0..n)
                .map(|i| StampedPose {
                    timestamp: i as f64 * dt,
                    world_from_cam: Pose::new(f(i as f64), Vector3::zeros()),
                })
                .collect(),
        )
    }

    #[test]
    fn a_bump_in_one_trajectory_gives_its_height_as_max() {
        // Straight line along x, 1 m in 10 steps; the second has a 0.3 m sideways bump at
        // poses 4 and 5 (someone walked by). Differences: 0 x 8, 0.3 x 2:
        // max 0.3, mean 0.06, rms sqrt(2 * 0.09 / 10) = sqrt(0.018).
        let first = path(|i| Vector3::new(0.1 * i, 0.0, 0.0), 10, 1.0 / 30.0);
        let second = path(
            |i| Vector3::new(0.1 * i, if i == 4.0 || i == 5.0 { 0.3 } else { 0.0 }, 0.0),
            10,
            1.0 / 30.0,
        );
        let c = compare_trajectories(&first, &second, &CompareOptions::default()).unwrap();
        assert_eq!(c.num_associated, 10);
        assert!((c.max - 0.3).abs() < 1e-12);
        assert!((c.mean - 0.06).abs() < 1e-12);
        assert!((c.rms - 0.018f64.sqrt()).abs() < 1e-12);
        assert!((c.first_path_length - 0.9).abs() < 1e-12);
        assert!(c.second_path_length > c.first_path_length);
        // Swapping the two gives the same numbers without alignment.
        let swapped = compare_trajectories(&second, &first, &CompareOptions::default()).unwrap();
        assert!((swapped.rms - c.rms).abs() < 1e-15);
        assert!((swapped.max - c.max).abs() < 1e-15);
    }

    #[test]
    fn alignment_removes_a_frame_change_and_the_result_serialises() {
        let first = path(
            |i| Vector3::new((0.3 * i).cos(), (0.3 * i).sin(), 0.02 * i),
            30,
            0.1,
        );
        let second = first.transformed(&Pose::new(
            Vector3::new(1.0, 2.0, 0.5),
            Vector3::new(0.0, 0.2, 1.0),
        ));
        let raw = compare_trajectories(&first, &second, &CompareOptions::default()).unwrap();
        assert!(raw.max > 1.0);
        let options = CompareOptions {
            align: AlignMode::Se3,
            ..Default::default()
        };
        let aligned = compare_trajectories(&first, &second, &options).unwrap();
        assert!(aligned.max < 1e-9);
        assert!((aligned.first_path_length - aligned.second_path_length).abs() < 1e-9);
        let json = serde_json::to_value(&aligned).unwrap();
        assert_eq!(json["options"]["align"], "se3");
        assert!(json["alignment"]["rotation"].is_array());
        assert_eq!(json["differences"].as_array().unwrap().len(), 30);
    }
}
