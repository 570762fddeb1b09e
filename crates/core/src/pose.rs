//! Poses and trajectories.
//!
//! A pose is a rigid transform named for what it maps: `world_from_cam` takes a point in the
//! camera frame to the world frame (`p_in_world = world_from_cam * p_in_cam`). Trajectories
//! always store camera-to-world poses, as the TUM format does.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};

/// A rigid transform in metres. The name of a variable says which frames it maps.
pub type Pose = Isometry3<f64>;

/// One timestamped camera pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StampedPose {
    /// Time in seconds.
    pub timestamp: f64,
    /// Camera-to-world transform.
    pub world_from_cam: Pose,
}

impl StampedPose {
    /// The camera centre in world coordinates.
    pub fn position(&self) -> Point3<f64> {
        Point3::from(self.world_from_cam.translation.vector)
    }
}

/// A sequence of stamped poses in increasing time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    /// The poses, in file order.
    pub poses: Vec<StampedPose>,
}

impl Trajectory {
    /// A trajectory from its poses.
    pub fn new(poses: Vec<StampedPose>) -> Self {
        Trajectory { poses }
    }

    /// Number of poses.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// True when there are no poses.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// The timestamps, in order.
    pub fn timestamps(&self) -> Vec<f64> {
        self.poses.iter().map(|p| p.timestamp).collect()
    }

    /// Camera centres in the world frame.
    pub fn positions(&self) -> Vec<Point3<f64>> {
        self.poses.iter().map(StampedPose::position).collect()
    }

    /// Total length of the path through the camera centres, in metres.
    pub fn path_length(&self) -> f64 {
        self.positions()
            .windows(2)
            .map(|w| (w[1] - w[0]).norm())
            .sum()
    }

    /// Every pose moved by `new_world_from_world` (a change of world frame).
    pub fn transformed(&self, new_world_from_world: &Pose) -> Trajectory {
        Trajectory::new(
            self.poses
                .iter()
                .map(|p| StampedPose {
                    timestamp: p.timestamp,
                    world_from_cam: new_world_from_world * p.world_from_cam,
                })
                .collect(),
        )
    }
}

/// Build a pose from a translation and a quaternion given as (qx, qy, qz, qw), as TUM orders them.
/// The quaternion is normalised; `None` when its norm is zero or not finite.
pub fn pose_from_tum(t: [f64; 3], q_xyzw: [f64; 4]) -> Option<Pose> {
    let q = nalgebra::Quaternion::new(q_xyzw[3], q_xyzw[0], q_xyzw[1], q_xyzw[2]);
    let norm = q.norm();
    if !norm.is_finite() || norm < 1e-12 || t.iter().any(|v| !v.is_finite()) {
        return None;
    }
    Some(Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// The angle of the rotation between two poses' orientations, radians, in [0, pi]. Computed as
/// `2 atan2(|v|, |w|)` of the relative quaternion: `UnitQuaternion::angle` goes through `acos(w)`,
/// which cannot resolve angles below about 1e-8 rad.
pub fn rotation_angle_between(a: &Pose, b: &Pose) -> f64 {
    let q = (a.rotation.inverse() * b.rotation).into_inner();
    2.0 * q.imag().norm().atan2(q.w.abs())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn small_rotation_angles_are_resolved() {
        let a = Pose::new(Vector3::zeros(), Vector3::new(0.3, -2.0, 1.0));
        for angle in [0.0, 1e-12, 1e-9, 1e-6, 0.5, std::f64::consts::PI - 1e-9] {
            let b = a * Pose::new(Vector3::zeros(), Vector3::new(0.0, angle, 0.0));
            let got = rotation_angle_between(&a, &b);
            assert!(
                (got - angle).abs() < 1e-15 + 1e-12 * angle,
                "{angle}: {got}"
            );
        }
    }
}
