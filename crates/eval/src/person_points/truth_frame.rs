//! Moving a run's map into the ground-truth world of its sequence.
//!
//! The SLAM world is the first keyframe's camera frame; it is moved to the true world with that
//! keyframe's true pose: `truth_from_slam = world_from_cam(true) * world_from_cam(SLAM)^-1`
//! (Umeyama on the keyframe positions is degenerate on a short, nearly straight path: the
//! rotation about the direction of travel is free).

use crate::Alignment;
use anyhow::{Context, Result};
use nalgebra::Point3;
use rdh_core::Trajectory;

/// SLAM world -> true world, from the first keyframe of `keyframes` and the pose of
/// `groundtruth` at its timestamp (within 0.1 ms).
pub fn slam_to_truth(groundtruth: &Trajectory, keyframes: &Trajectory) -> Result<Alignment> {
    let first = keyframes
        .poses
        .first()
        .context("the run has no keyframes, so its map cannot be placed in the true world")?;
    let truth = groundtruth
        .poses
        .iter()
        .find(|g| (g.timestamp - first.timestamp).abs() < 1e-4)
        .with_context(|| {
            format!(
                "the first keyframe ({:.6}) has no ground-truth pose",
                first.timestamp
            )
        })?;
    Ok(Alignment::from_pose(
        &(truth.world_from_cam * first.world_from_cam.inverse()),
    ))
}

/// The map's points moved with `align` (SLAM world -> true world).
pub fn map_in_truth(map: &[[f32; 3]], align: &Alignment) -> Vec<Point3<f64>> {
    map.iter()
        .map(|p| {
            align.transform_point(&Point3::new(
                f64::from(p[0]),
                f64::from(p[1]),
                f64::from(p[2]),
            ))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Vector3};
    use rdh_core::StampedPose;

    #[test]
    fn the_first_keyframe_lands_on_its_true_pose() {
        let truth_pose = Isometry3::new(Vector3::new(1.0, 2.0, 0.5), Vector3::new(0.1, -0.4, 0.2));
        let slam_pose = Isometry3::new(Vector3::new(0.0, 0.1, 0.0), Vector3::new(0.0, 0.3, 0.0));
        let gt = Trajectory::new(vec![StampedPose {
            timestamp: 1.0,
            world_from_cam: truth_pose,
        }]);
        let kf = Trajectory::new(vec![StampedPose {
            timestamp: 1.00001,
            world_from_cam: slam_pose,
        }]);
        let align = slam_to_truth(&gt, &kf).unwrap();
        // A point 1 m in front of the keyframe's camera, in the SLAM world, then in the truth.
        let p_slam = slam_pose * Point3::new(0.0, 0.0, 1.0);
        let moved = map_in_truth(
            &[[p_slam.x as f32, p_slam.y as f32, p_slam.z as f32]],
            &align,
        );
        let expected = truth_pose * Point3::new(0.0, 0.0, 1.0);
        assert!(
            (moved[0] - expected).norm() < 1e-6,
            "{moved:?} vs {expected}"
        );
        assert!(slam_to_truth(&gt, &Trajectory::new(vec![])).is_err());
        let late = Trajectory::new(vec![StampedPose {
            timestamp: 2.0,
            world_from_cam: slam_pose,
        }]);
        assert!(slam_to_truth(&gt, &late).is_err());
    }
}
