//! Timestamp association of two trajectories, exactly as evo does it
//! (`evo.core.sync.associate_trajectories` with the default `nearest_time` method and
//! `matching_time_indices`, evo 1.38).
//!
//! Model: both trajectories are on the same clock, up to a constant `offset_2` that is added
//! to the second trajectory's stamps for matching only (the returned poses keep their own
//! stamps). The trajectory with fewer poses is walked in order (the second one when both have
//! the same length); each of its stamps is matched to the nearest stamp of the other
//! trajectory and kept when the absolute difference is at most `max_diff`. Poses are snapped,
//! never interpolated. One pose of the longer trajectory may be matched more than once, as in
//! evo.
//!
//! Nearest-stamp search, as evo 1.38 does it: when the longer trajectory's (offset) stamps are
//! sorted, a binary search picks the neighbour below or above; on an exact tie the earlier
//! stamp wins. Unsorted stamps fall back to a linear search (argmin of the absolute difference,
//! first index on ties).

use crate::error::{EvalError, Result};
use rdh_core::pose::Trajectory;
use serde::Serialize;

/// evo's default maximum timestamp difference for association (`--t_max_diff`), seconds.
pub const DEFAULT_MAX_DIFF: f64 = 0.01;

/// How two trajectories are associated in time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AssociationOptions {
    /// Largest accepted absolute timestamp difference, seconds (evo `--t_max_diff`,
    /// default 0.01).
    pub max_diff: f64,
    /// Constant offset added to the second trajectory's stamps before matching, seconds
    /// (evo `--t_offset`, default 0).
    pub offset_2: f64,
}

impl Default for AssociationOptions {
    fn default() -> Self {
        AssociationOptions {
            max_diff: DEFAULT_MAX_DIFF,
            offset_2: 0.0,
        }
    }
}

/// Two trajectories reduced to their associated poses, pose `k` of `first` matching pose `k`
/// of `second`.
#[derive(Debug, Clone, PartialEq)]
pub struct Associated {
    /// The associated poses of the first trajectory, in matching order.
    pub first: Trajectory,
    /// The associated poses of the second trajectory, in matching order.
    pub second: Trajectory,
    /// For each association, the indices into the original first and second trajectories.
    pub pairs: Vec<(usize, usize)>,
}

impl Associated {
    /// Number of associated pose pairs.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// True when nothing is associated (never the case for a value returned by
    /// [`associate`]).
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }
}

/// For each stamp of `stamps_1`, the index of the best-matching stamp of `stamps_2 + offset_2`
/// within `max_diff`: evo's `matching_time_indices`. Returns the matching index lists
/// `(indices_1, indices_2)`.
pub fn matching_time_indices(
    stamps_1: &[f64],
    stamps_2: &[f64],
    max_diff: f64,
    offset_2: f64,
) -> (Vec<usize>, Vec<usize>) {
    let stamps_2: Vec<f64> = stamps_2.iter().map(|s| s + offset_2).collect();
    let mut indices_1 = Vec::new();
    let mut indices_2 = Vec::new();
    if stamps_2.is_empty() {
        return (indices_1, indices_2);
    }
    let sorted = stamps_2.windows(2).all(|w| w[1] - w[0] >= 0.0);
    if !sorted {
        for (index_1, &stamp_1) in stamps_1.iter().enumerate() {
            // argmin of |stamps_2 - stamp_1|, first index on ties (numpy's argmin).
            let mut best = 0;
            let mut best_diff = (stamps_2[0] - stamp_1).abs();
            for (index_2, &stamp_2) in stamps_2.iter().enumerate().skip(1) {
                let diff = (stamp_2 - stamp_1).abs();
                if diff < best_diff {
                    best = index_2;
                    best_diff = diff;
                }
            }
            if best_diff <= max_diff {
                indices_1.push(index_1);
                indices_2.push(best);
            }
        }
        return (indices_1, indices_2);
    }

    let first = stamps_2[0];
    let last = stamps_2[stamps_2.len() - 1];
    for (index_1, &stamp_1) in stamps_1.iter().enumerate() {
        if stamp_1 < first - max_diff || stamp_1 > last + max_diff {
            continue;
        }
        // numpy.searchsorted(stamps_2, stamp_1, side="right"), clamped to the last index.
        let upper = stamps_2
            .partition_point(|&s| s <= stamp_1)
            .min(stamps_2.len() - 1);
        let diff_ub = stamps_2[upper] - stamp_1;
        let diff_lb = if upper > 0 {
            stamp_1 - stamps_2[upper - 1]
        } else {
            f64::INFINITY
        };
        let best = if diff_ub <= max_diff && diff_ub < diff_lb {
            upper
        } else if diff_lb <= max_diff && diff_lb <= diff_ub {
            upper - 1
        } else {
            continue;
        };
        indices_1.push(index_1);
        indices_2.push(best);
    }
    (indices_1, indices_2)
}

/// Associate `first` and `second` by timestamp as evo's `associate_trajectories` does (see
/// the module doc). The first trajectory is the reference in evo's command-line tools.
///
/// Errors: an empty trajectory, a non-finite stamp, a negative or non-finite `max_diff`, or no
/// association at all ([`EvalError::NoAssociation`]).
pub fn associate(
    first: &Trajectory,
    second: &Trajectory,
    options: &AssociationOptions,
) -> Result<Associated> {
    check_stamps(first, "first")?;
    check_stamps(second, "second")?;
    if !options.max_diff.is_finite() || options.max_diff < 0.0 {
        return Err(EvalError::InvalidOption(format!(
            "max_diff must be a finite number >= 0, got {}",
            options.max_diff
        )));
    }
    if !options.offset_2.is_finite() {
        return Err(EvalError::InvalidOption(format!(
            "offset_2 must be finite, got {}",
            options.offset_2
        )));
    }

    // Start from the trajectory with fewer poses (the second one on a tie), as evo does.
    let second_longer = second.len() > first.len();
    let (short, long, offset) = if second_longer {
        (first, second, options.offset_2)
    } else {
        (second, first, -options.offset_2)
    };
    let (short_ids, long_ids) = matching_time_indices(
        &short.timestamps(),
        &long.timestamps(),
        options.max_diff,
        offset,
    );
    if short_ids.is_empty() {
        return Err(EvalError::NoAssociation {
            first: first.len(),
            second: second.len(),
            max_diff: options.max_diff,
            offset: options.offset_2,
        });
    }
    let pairs: Vec<(usize, usize)> = if second_longer {
        short_ids.into_iter().zip(long_ids).collect()
    } else {
        long_ids.into_iter().zip(short_ids).collect()
    };
    let pick = |trajectory: &Trajectory, ids: Vec<usize>| {
        Trajectory::new(ids.into_iter().map(|i| trajectory.poses[i]).collect())
    };
    Ok(Associated {
        first: pick(first, pairs.iter().map(|p| p.0).collect()),
        second: pick(second, pairs.iter().map(|p| p.1).collect()),
        pairs,
    })
}

fn check_stamps(trajectory: &Trajectory, name: &'static str) -> Result<()> {
    if trajectory.is_empty() {
        return Err(EvalError::EmptyTrajectory(name));
    }
    if trajectory.poses.iter().any(|p| !p.timestamp.is_finite()) {
        return Err(EvalError::NonFinite(name));
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic on failure
mod tests {
    use super::*;
    use rdh_core::pose::{Pose, StampedPose};

    fn traj(stamps: &[f64]) -> Trajectory {
        Trajectory::new(
            stamps
                .iter()
                .enumerate()
                .map(|(i, &t)| StampedPose {
                    timestamp: t,
                    world_from_cam: Pose::translation(i as f64, 0.0, 0.0),
                })
                .collect(),
        )
    }

    #[test]
    fn jitter_and_missing_stamps() {
        // Reference at 30 Hz; the estimate jitters by a few ms, misses frames 2 and 5, and its
        // last stamp is 11.7 ms from the nearest reference stamp.
        let reference: Vec<f64> = (0..8).map(|i| i as f64 / 30.0).collect();
        let estimate = [0.002, 0.0313, 0.1030, 0.1290, 0.2012, 0.2450];
        // 0.002 -> 0 (2 ms), 0.0313 -> 1 (2 ms), 0.1030 -> 3 (3 ms), 0.1290 -> 4 (4.3 ms),
        // 0.2012 -> 6 (1.2 ms), 0.2450 -> 7 (11.7 ms > 10 ms: dropped).
        let a = associate(
            &traj(&reference),
            &traj(&estimate),
            &AssociationOptions::default(),
        )
        .unwrap();
        assert_eq!(a.pairs, vec![(0, 0), (1, 1), (3, 2), (4, 3), (6, 4)]);
        assert_eq!(a.first.len(), 5);
        assert_eq!(a.second.len(), 5);
        assert_eq!(a.first.poses[2].timestamp, reference[3]);
        assert_eq!(a.second.poses[2].timestamp, 0.1030);
        // Poses travel with their stamps.
        assert_eq!(a.second.poses[4].world_from_cam.translation.x, 4.0);
        assert_eq!(a.first.poses[4].world_from_cam.translation.x, 6.0);
    }

    #[test]
    fn shorter_trajectory_is_walked_and_offset_applies_to_the_second() {
        // The second trajectory is longer; its clock is 100 s ahead.
        let first = traj(&[1.0, 2.0, 3.0]);
        let second = traj(&[100.5, 101.0, 101.5, 102.004, 102.5, 103.02]);
        let options = AssociationOptions {
            max_diff: 0.01,
            offset_2: -100.0,
        };
        let a = associate(&first, &second, &options).unwrap();
        assert_eq!(a.pairs, vec![(0, 1), (1, 3)]);
        // Stamps are not shifted in the output.
        assert_eq!(a.second.poses[1].timestamp, 102.004);
        // Without the offset nothing matches, and that is an error.
        let e = associate(&first, &second, &AssociationOptions::default()).unwrap_err();
        assert!(matches!(
            e,
            EvalError::NoAssociation {
                first: 3,
                second: 6,
                ..
            }
        ));
    }

    #[test]
    fn first_longer_uses_negated_offset() {
        let first = traj(&[0.0, 1.0, 2.0, 3.0]);
        let second = traj(&[10.0, 12.0]);
        let options = AssociationOptions {
            max_diff: 0.01,
            offset_2: -10.0,
        };
        let a = associate(&first, &second, &options).unwrap();
        assert_eq!(a.pairs, vec![(0, 0), (2, 1)]);
    }

    #[test]
    fn a_long_pose_can_match_twice_and_ties_go_to_the_earlier_stamp() {
        let options = AssociationOptions {
            max_diff: 0.5,
            offset_2: 0.0,
        };
        // Equal lengths: the second trajectory is walked. 0.25 is exactly (in binary) 0.25 away
        // from both 0.0 and 0.5, so the earlier stamp 0.0 wins, twice; 9.0 is out of range.
        let a = associate(&traj(&[0.0, 0.5, 3.0]), &traj(&[0.25, 0.25, 9.0]), &options).unwrap();
        assert_eq!(a.pairs, vec![(0, 0), (0, 1)]);
        assert_eq!(a.first.poses[0], a.first.poses[1]);
        // Not a tie: 0.3 is nearer 0.5.
        let a = associate(&traj(&[0.0, 0.5, 3.0]), &traj(&[0.3, 2.9, 9.0]), &options).unwrap();
        assert_eq!(a.pairs, vec![(1, 0), (2, 1)]);
    }

    #[test]
    fn unsorted_stamps_use_linear_search() {
        let first = traj(&[3.0, 1.0, 2.0, 0.0]);
        let second = traj(&[0.001, 2.002, 9.0]);
        let a = associate(&first, &second, &AssociationOptions::default()).unwrap();
        assert_eq!(a.pairs, vec![(3, 0), (2, 1)]);
    }

    #[test]
    fn max_diff_is_inclusive_and_checked() {
        let a = associate(
            &traj(&[0.0, 1.0]),
            &traj(&[0.25, 1.5]),
            &AssociationOptions {
                max_diff: 0.25,
                offset_2: 0.0,
            },
        )
        .unwrap();
        assert_eq!(a.pairs, vec![(0, 0)]);
        let bad = AssociationOptions {
            max_diff: -1.0,
            offset_2: 0.0,
        };
        assert!(matches!(
            associate(&traj(&[0.0]), &traj(&[0.0]), &bad),
            Err(EvalError::InvalidOption(_))
        ));
        assert!(matches!(
            associate(&traj(&[]), &traj(&[0.0]), &AssociationOptions::default()),
            Err(EvalError::EmptyTrajectory("first"))
        ));
    }
}
