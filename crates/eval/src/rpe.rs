//! Relative pose error, translation part: what `evo_rpe tum reference estimate` reports with
//! its default pose relation.
//!
//! Model (TUM RGB-D benchmark notation, evo's `RPE.rpe_base`): for a pose pair `(i, j)` with
//! reference poses `Q` and estimate poses `P` (camera-to-world),
//! `E_ij = (Q_i⁻¹ Q_j)⁻¹ (P_i⁻¹ P_j)` and the error is `|translation(E_ij)|`, metres. This
//! measures local drift: a constant change of world frame cancels out.
//!
//! Pose pairs, as evo's `filters` build them (on the **estimate**, after alignment, unless
//! `pairs_from_reference`):
//! - [`Delta::Frames`] `d` (evo `--delta d`, default 1 frame): consecutive pairs
//!   `(0, d), (d, 2d), …`; with `all_pairs`, every `(i, i + d)`.
//! - [`Delta::Metres`] `d` (evo `--delta d --delta_unit m`): walking the path from pose 0, the
//!   path length is accumulated pose to pose and a pose is kept as soon as the accumulation
//!   reaches `d` (then the accumulation restarts from 0); pairs are consecutive kept poses
//!   (`filter_pairs_by_path` with `all_pairs = false`, the default). With `all_pairs`, for
//!   every `i` the later pose whose path distance from `i` is nearest `d` is taken if within
//!   `d · rel_delta_tol`.
//!
//! With alignment (evo `-a`, `-s`), the estimate is aligned first, on all associated poses,
//! then pairs and errors are computed. An SE(3) alignment leaves the RPE unchanged (up to
//! rounding); a scale correction does not. In metre mode the result also has the drift per
//! metre, each error divided by `d`.

use crate::align::{align_trajectory, AlignMode, Alignment};
use crate::associate::{associate, AssociationOptions};
use crate::error::{EvalError, Result};
use crate::stats::ErrorStats;
use nalgebra::Point3;
use rdh_core::pose::Trajectory;
use serde::Serialize;

/// The distance between the two poses of a pair.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Delta {
    /// A number of frames (poses after association), at least 1.
    Frames(usize),
    /// A path length in metres, greater than 0.
    Metres(f64),
}

impl Default for Delta {
    /// evo's default: 1 frame.
    fn default() -> Self {
        Delta::Frames(1)
    }
}

/// Settings of an RPE evaluation. The defaults are evo_rpe's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RpeOptions {
    /// Timestamp association (evo `--t_max_diff`, `--t_offset`).
    pub association: AssociationOptions,
    /// Alignment of the estimate before the pairs are formed (evo `-a`, `-s`,
    /// `--align_origin`).
    pub align: AlignMode,
    /// Pair distance (evo `--delta`, `--delta_unit`; default 1 frame).
    pub delta: Delta,
    /// Use all pairs instead of consecutive pairs (evo `--all_pairs`, default false).
    pub all_pairs: bool,
    /// Relative tolerance on the metre delta in `all_pairs` mode (evo `--delta_tol`, 0.1).
    pub rel_delta_tol: f64,
    /// Form the pairs on the reference instead of the estimate (evo `--pairs_from_reference`,
    /// default false).
    pub pairs_from_reference: bool,
}

impl Default for RpeOptions {
    fn default() -> Self {
        RpeOptions {
            association: AssociationOptions::default(),
            align: AlignMode::None,
            delta: Delta::default(),
            all_pairs: false,
            rel_delta_tol: 0.1,
            pairs_from_reference: false,
        }
    }
}

/// The error of one pose pair.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PairError {
    /// Index of the first pose in the associated trajectories.
    pub from_index: usize,
    /// Index of the second pose in the associated trajectories.
    pub to_index: usize,
    /// The estimate's timestamp of the first pose, seconds.
    pub from_timestamp: f64,
    /// The estimate's timestamp of the second pose, seconds (evo plots errors over these).
    pub to_timestamp: f64,
    /// Translational relative error, metres.
    pub error: f64,
}

/// The result of an RPE evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RpeResult {
    /// The settings used (the association part only applies when `association` is `Some`).
    pub options: RpeOptions,
    /// The association settings, `None` when the input was associated beforehand.
    pub association: Option<AssociationOptions>,
    /// Number of reference poses before association.
    pub num_reference_poses: usize,
    /// Number of estimate poses before association.
    pub num_estimate_poses: usize,
    /// Number of associated pose pairs in time.
    pub num_associated: usize,
    /// The transform applied to the estimate, `None` without alignment.
    pub alignment: Option<Alignment>,
    /// Statistics of the per-pair errors, metres.
    pub stats: ErrorStats,
    /// In metre mode, statistics of the errors divided by the delta: translational drift in
    /// metres per metre travelled (multiply by 100 for %).
    pub drift_per_metre: Option<ErrorStats>,
    /// Per-pair errors in pair order.
    pub pairs: Vec<PairError>,
}

/// RPE of `estimate` against `reference`: associate by timestamp, then
/// [`rpe_associated`].
pub fn rpe(
    reference: &Trajectory,
    estimate: &Trajectory,
    options: &RpeOptions,
) -> Result<RpeResult> {
    let associated = associate(reference, estimate, &options.association)?;
    let mut result = rpe_associated(&associated.first, &associated.second, options)?;
    result.association = Some(options.association);
    result.num_reference_poses = reference.len();
    result.num_estimate_poses = estimate.len();
    Ok(result)
}

/// RPE of trajectories that already correspond pose by pose; `options.association` is not
/// used.
pub fn rpe_associated(
    reference: &Trajectory,
    estimate: &Trajectory,
    options: &RpeOptions,
) -> Result<RpeResult> {
    if reference.is_empty() {
        return Err(EvalError::EmptyTrajectory("reference"));
    }
    if estimate.is_empty() {
        return Err(EvalError::EmptyTrajectory("estimate"));
    }
    let (aligned, alignment) = align_trajectory(estimate, reference, options.align)?;
    let pairing = if options.pairs_from_reference {
        reference
    } else {
        &aligned
    };
    let ids = match options.delta {
        Delta::Frames(d) => {
            if d == 0 {
                return Err(EvalError::InvalidOption(
                    "RPE delta in frames must be at least 1".to_string(),
                ));
            }
            pairs_by_index(pairing.len(), d, options.all_pairs)
        }
        Delta::Metres(d) => {
            if !(d.is_finite() && d > 0.0) {
                return Err(EvalError::InvalidOption(format!(
                    "RPE delta in metres must be > 0, got {d}"
                )));
            }
            if !(options.rel_delta_tol.is_finite() && options.rel_delta_tol >= 0.0) {
                return Err(EvalError::InvalidOption(format!(
                    "rel_delta_tol must be >= 0, got {}",
                    options.rel_delta_tol
                )));
            }
            pairs_by_path(
                &pairing.positions(),
                d,
                d * options.rel_delta_tol,
                options.all_pairs,
            )
        }
    };
    if ids.is_empty() {
        let (delta, unit) = match options.delta {
            Delta::Frames(d) => (d as f64, "frames"),
            Delta::Metres(d) => (d, "m"),
        };
        return Err(EvalError::NoPairs { delta, unit });
    }

    let pairs: Vec<PairError> = ids
        .iter()
        .map(|&(i, j)| {
            let q = |k: usize| reference.poses[k].world_from_cam;
            let p = |k: usize| aligned.poses[k].world_from_cam;
            let q_rel = q(i).inverse() * q(j);
            let p_rel = p(i).inverse() * p(j);
            let e = q_rel.inverse() * p_rel;
            PairError {
                from_index: i,
                to_index: j,
                from_timestamp: aligned.poses[i].timestamp,
                to_timestamp: aligned.poses[j].timestamp,
                error: e.translation.vector.norm(),
            }
        })
        .collect();
    let errors: Vec<f64> = pairs.iter().map(|p| p.error).collect();
    if errors.iter().any(|e| !e.is_finite()) {
        return Err(EvalError::NonFinite("estimate or reference"));
    }
    let drift_per_metre = match options.delta {
        Delta::Metres(d) => Some(ErrorStats::scaled(&errors, d)?),
        Delta::Frames(_) => None,
    };
    Ok(RpeResult {
        options: *options,
        association: None,
        num_reference_poses: reference.len(),
        num_estimate_poses: estimate.len(),
        num_associated: reference.len(),
        alignment,
        stats: ErrorStats::from_errors(&errors)?,
        drift_per_metre,
        pairs,
    })
}

/// Index pairs `delta` frames apart (evo's `filter_pairs_by_index`).
pub fn pairs_by_index(len: usize, delta: usize, all_pairs: bool) -> Vec<(usize, usize)> {
    if delta == 0 {
        return Vec::new();
    }
    if all_pairs {
        (0..len)
            .filter(|i| i + delta < len)
            .map(|i| (i, i + delta))
            .collect()
    } else {
        let ids: Vec<usize> = (0..len).step_by(delta).collect();
        ids.windows(2).map(|w| (w[0], w[1])).collect()
    }
}

/// Index pairs `delta` metres of path apart (evo's `filter_pairs_by_path`; `tol` is only used
/// with `all_pairs`).
pub fn pairs_by_path(
    positions: &[Point3<f64>],
    delta: f64,
    tol: f64,
    all_pairs: bool,
) -> Vec<(usize, usize)> {
    if positions.is_empty() {
        return Vec::new();
    }
    if all_pairs {
        // Accumulated distances from the start, as geometry.accumulated_distances.
        let mut distances = Vec::with_capacity(positions.len());
        let mut total = 0.0;
        distances.push(0.0);
        for w in positions.windows(2) {
            total += (w[0] - w[1]).norm();
            distances.push(total);
        }
        let mut pairs = Vec::new();
        for i in 0..distances.len() - 1 {
            // argmin over later poses of |distance from i - delta|, first on ties.
            let mut best = i + 1;
            let mut best_diff = f64::INFINITY;
            for (j, d) in distances.iter().enumerate().skip(i + 1) {
                let diff = ((d - distances[i]) - delta).abs();
                if diff < best_diff {
                    best = j;
                    best_diff = diff;
                }
            }
            if best_diff <= tol {
                pairs.push((i, best));
            }
        }
        pairs
    } else {
        let mut ids = vec![0];
        let mut current = 0.0;
        for i in 1..positions.len() {
            current += (positions[i] - positions[i - 1]).norm();
            if current >= delta {
                ids.push(i);
                current = 0.0;
            }
        }
        ids.windows(2).map(|w| (w[0], w[1])).collect()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic on failure
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use rdh_core::pose::{Pose, StampedPose};

    fn along_x(xs: &[f64]) -> Trajectory {
        Trajectory::new(
            xs.iter()
                .enumerate()
                .map(|(i, &x)| StampedPose {
                    timestamp: i as f64,
                    world_from_cam: Pose::translation(x, 0.0, 0.0),
                })
                .collect(),
        )
    }

    fn frames(d: usize) -> RpeOptions {
        RpeOptions {
            delta: Delta::Frames(d),
            ..Default::default()
        }
    }

    #[test]
    fn hand_checked_four_poses() {
        // Reference centres on x at 0, 1, 2, 3; estimate at 0, 1.1, 2.0, 3.3; no rotation.
        // Relative motions: reference 1, 1, 1; estimate 1.1, 0.9, 1.3.
        let reference = along_x(&[0.0, 1.0, 2.0, 3.0]);
        let estimate = along_x(&[0.0, 1.1, 2.0, 3.3]);

        // delta 1 frame: pairs (0,1) (1,2) (2,3), errors 0.1, 0.1, 0.3;
        // rmse = sqrt(0.11 / 3) = 0.191485, mean = 0.5 / 3, median 0.1, max 0.3.
        let r = rpe(&reference, &estimate, &frames(1)).unwrap();
        let e: Vec<f64> = r.pairs.iter().map(|p| p.error).collect();
        assert_eq!(e.len(), 3);
        for (got, want) in e.iter().zip([0.1, 0.1, 0.3]) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        assert!((r.stats.rmse - 0.191485).abs() < 1e-6);
        assert!((r.stats.mean - 0.5 / 3.0).abs() < 1e-12);
        assert!((r.stats.median - 0.1).abs() < 1e-12);
        assert_eq!(r.pairs[2].to_timestamp, 3.0);
        assert!(r.drift_per_metre.is_none());

        // delta 2 frames: only (0, 2) (ids 0, 2); both moved 2.0: error 0.
        let r = rpe(&reference, &estimate, &frames(2)).unwrap();
        assert_eq!(r.pairs.len(), 1);
        assert_eq!((r.pairs[0].from_index, r.pairs[0].to_index), (0, 2));
        assert!(r.stats.max < 1e-12);

        // delta 1 m, pairs on the estimate (evo's default): path steps 1.1 (>= 1: keep 1),
        // 0.9 (< 1), 0.9 + 1.3 = 2.2 (keep 3): pairs (0,1) (1,3), errors 0.1 and
        // |2.2 - 2.0| = 0.2. Drift per metre = errors / 1 m.
        let metres = RpeOptions {
            delta: Delta::Metres(1.0),
            ..Default::default()
        };
        let r = rpe(&reference, &estimate, &metres).unwrap();
        let ids: Vec<_> = r.pairs.iter().map(|p| (p.from_index, p.to_index)).collect();
        assert_eq!(ids, vec![(0, 1), (1, 3)]);
        assert!((r.pairs[1].error - 0.2).abs() < 1e-12);
        assert!((r.stats.mean - 0.15).abs() < 1e-12);
        assert!((r.drift_per_metre.unwrap().mean - 0.15).abs() < 1e-12);

        // The same with pairs from the reference: steps 1, 1, 1: pairs (0,1) (1,2) (2,3).
        let r = rpe(
            &reference,
            &estimate,
            &RpeOptions {
                pairs_from_reference: true,
                ..metres
            },
        )
        .unwrap();
        assert_eq!(r.pairs.len(), 3);
        assert!((r.stats.max - 0.3).abs() < 1e-12);

        // 2 m: drift per metre halves the errors.
        let r = rpe(
            &reference,
            &estimate,
            &RpeOptions {
                delta: Delta::Metres(2.0),
                ..metres
            },
        )
        .unwrap();
        // estimate steps 1.1, 2.0 (keep 2), 1.3: pair (0,2), error 0.
        assert_eq!(r.pairs.len(), 1);
        assert!(r.stats.max < 1e-12);
    }

    #[test]
    fn the_error_is_measured_in_the_reference_local_frame() {
        // Reference turns 90 degrees about z at pose 1 and then moves along its own x axis
        // (world +y); the estimate moves in world x all the way. With E = (Q_i^-1 Q_j)^-1
        // (P_i^-1 P_j): pair (0,1): both move 1 along x, the reference also rotates; the
        // translation of E is R_qrel^T (t_p - t_q) = 0. Pair (1,2): reference moves (1,0,0) in
        // its frame, estimate (1,0,0) in its (unrotated) frame: error 0 as well, although the
        // positions drift apart.
        let rz = Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let q1 = Pose::new(Vector3::new(1.0, 0.0, 0.0), rz);
        let q2 = q1 * Pose::translation(1.0, 0.0, 0.0);
        let reference = Trajectory::new(
            [Pose::identity(), q1, q2]
                .iter()
                .enumerate()
                .map(|(i, p)| StampedPose {
                    timestamp: i as f64,
                    world_from_cam: *p,
                })
                .collect(),
        );
        let estimate = along_x(&[0.0, 1.0, 2.0]);
        let r = rpe(&reference, &estimate, &frames(1)).unwrap();
        assert!(r.stats.max < 1e-12, "{:?}", r.pairs);
        assert!((q2.translation.vector - Vector3::new(1.0, 1.0, 0.0)).norm() < 1e-12);
        // If the estimate also moved 2 along its x in the second step, the error is 1.
        let estimate = along_x(&[0.0, 1.0, 3.0]);
        let r = rpe(&reference, &estimate, &frames(1)).unwrap();
        assert!((r.pairs[1].error - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_change_of_world_frame_cancels_and_alignment_does_not_matter() {
        let reference = Trajectory::new(
            (0..12)
                .map(|i| {
                    let f = i as f64;
                    StampedPose {
                        timestamp: f,
                        world_from_cam: Pose::new(
                            Vector3::new(f.sin(), 0.3 * f, (0.5 * f).cos()),
                            Vector3::new(0.1 * f, -0.05 * f, 0.2),
                        ),
                    }
                })
                .collect(),
        );
        let moved = reference.transformed(&Pose::new(
            Vector3::new(5.0, 1.0, -2.0),
            Vector3::new(1.0, 0.5, -0.2),
        ));
        for align in [AlignMode::None, AlignMode::Se3, AlignMode::Origin] {
            let r = rpe(
                &reference,
                &moved,
                &RpeOptions {
                    align,
                    ..Default::default()
                },
            )
            .unwrap();
            assert!(r.stats.max < 1e-9, "{align:?}: {}", r.stats.max);
        }
    }

    #[test]
    fn pair_filters_match_evo() {
        assert_eq!(pairs_by_index(7, 3, false), vec![(0, 3), (3, 6)]);
        assert_eq!(
            pairs_by_index(7, 3, true),
            vec![(0, 3), (1, 4), (2, 5), (3, 6)]
        );
        assert_eq!(pairs_by_index(3, 5, false), vec![]);
        let p: Vec<_> = [0.0, 0.4, 1.0, 1.5, 2.1, 3.0]
            .iter()
            .map(|&x| Point3::new(x, 0.0, 0.0))
            .collect();
        // Consecutive: 0.4, 1.0 (keep 2), 0.5, 1.1 (keep 4), 0.9: ids 0 2 4.
        assert_eq!(pairs_by_path(&p, 1.0, 0.0, false), vec![(0, 2), (2, 4)]);
        // All pairs, tol 0.11 (path distances from i; nearest to 1.0):
        //   i=0: 0.4 1.0 1.5 2.1 3.0 -> j=2 (diff 0)      kept
        //   i=1: 0.6 1.1 1.7 2.6     -> j=3 (diff 0.1)    kept
        //   i=2: 0.5 1.1 2.0         -> j=4 (diff 0.1)    kept
        //   i=3: 0.6 1.5             -> j=4 (diff 0.4)    rejected
        //   i=4: 0.9                 -> j=5 (diff 0.1)    kept
        let all = pairs_by_path(&p, 1.0, 0.11, true);
        assert_eq!(all, vec![(0, 2), (1, 3), (2, 4), (4, 5)]);
    }

    #[test]
    fn bad_deltas_are_errors() {
        let t = along_x(&[0.0, 1.0, 2.0]);
        assert!(matches!(
            rpe(&t, &t, &frames(0)),
            Err(EvalError::InvalidOption(_))
        ));
        assert!(matches!(
            rpe(&t, &t, &frames(5)),
            Err(EvalError::NoPairs { unit: "frames", .. })
        ));
        let far = RpeOptions {
            delta: Delta::Metres(10.0),
            ..Default::default()
        };
        assert!(matches!(
            rpe(&t, &t, &far),
            Err(EvalError::NoPairs { unit: "m", .. })
        ));
        let zero = RpeOptions {
            delta: Delta::Metres(0.0),
            ..Default::default()
        };
        assert!(matches!(
            rpe(&t, &t, &zero),
            Err(EvalError::InvalidOption(_))
        ));
    }
}
