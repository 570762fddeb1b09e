//! TUM trajectory files: one pose per line, `timestamp tx ty tz qx qy qz qw`, camera-to-world,
//! metres and seconds; `#` starts a comment line. This is what evo, the TUM benchmark tools and
//! ORB-SLAM2's `CameraTrajectory.txt` use.
//!
//! ```
//! use rdh_core::tum::{format_tum, parse_tum};
//! use std::path::Path;
//!
//! let text = "# timestamp tx ty tz qx qy qz qw\n\
//!             1.0 0.5 0 0 0 0 0 1\n\
//!             1.1 0.6 0 0 0 0 0.7071068 0.7071068\n";
//! let trajectory = parse_tum(text, Path::new("example.txt"))?;
//! assert_eq!(trajectory.len(), 2);
//! assert!((trajectory.poses[1].position().x - 0.6).abs() < 1e-12);
//! // Written back, it reads as the same poses.
//! let again = parse_tum(&format_tum(&trajectory), Path::new("again.txt"))?;
//! assert!((again.poses[1].world_from_cam.rotation.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
//! // A line with a missing value names the file and the line.
//! let error = parse_tum("1.0 0 0 0 0 0 1\n", Path::new("short.txt")).unwrap_err();
//! assert!(error.to_string().contains("short.txt"), "{error}");
//! # Ok::<(), rdh_core::CoreError>(())
//! ```

use crate::atomic::write_atomic;
use crate::error::{CoreError, Result};
use crate::pose::{pose_from_tum, StampedPose, Trajectory};
use crate::text_lines::{data_lines, parse_error};
use std::fmt::Write as _;
use std::path::Path;

/// Parse the text of a TUM trajectory; `path` only names the source in errors.
pub fn parse_tum(text: &str, path: &Path) -> Result<Trajectory> {
    let mut poses = Vec::new();
    for (number, line) in data_lines(text) {
        let bad = |message: String| parse_error(path, number, message);
        let values: Vec<f64> = line
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|s| !s.is_empty())
            .map(|s| {
                s.parse::<f64>()
                    .map_err(|_| bad(format!("`{s}` is not a number")))
            })
            .collect::<Result<_>>()?;
        if values.len() != 8 {
            return Err(bad(format!(
                "expected 8 values `timestamp tx ty tz qx qy qz qw`, found {}",
                values.len()
            )));
        }
        let world_from_cam = pose_from_tum(
            [values[1], values[2], values[3]],
            [values[4], values[5], values[6], values[7]],
        )
        .ok_or_else(|| bad("non-finite translation or zero quaternion".into()))?;
        if !values[0].is_finite() {
            return Err(bad("timestamp is not finite".into()));
        }
        poses.push(StampedPose {
            timestamp: values[0],
            world_from_cam,
        });
    }
    Ok(Trajectory::new(poses))
}

/// Read a TUM trajectory file.
pub fn read_tum(path: &Path) -> Result<Trajectory> {
    let text = std::fs::read_to_string(path).map_err(|e| CoreError::io(path, e))?;
    parse_tum(&text, path)
}

/// Format a trajectory as TUM text. Numbers use the shortest form that reads back exactly.
pub fn format_tum(trajectory: &Trajectory) -> String {
    let mut out = String::from("# timestamp tx ty tz qx qy qz qw (camera-to-world, metres)\n");
    for p in &trajectory.poses {
        let t = p.world_from_cam.translation.vector;
        let q = p.world_from_cam.rotation.quaternion();
        let _ = writeln!(
            out,
            "{} {} {} {} {} {} {} {}",
            p.timestamp, t.x, t.y, t.z, q.i, q.j, q.k, q.w
        );
    }
    out
}

/// Write a TUM trajectory file atomically.
pub fn write_tum(path: &Path, trajectory: &Trajectory) -> Result<()> {
    write_atomic(path, format_tum(trajectory).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Vector3};

    #[test]
    fn round_trip_is_exact() {
        let poses = (0..5)
            .map(|i| StampedPose {
                timestamp: 1305031102.175304 + i as f64 / 30.0,
                world_from_cam: Isometry3::new(
                    Vector3::new(0.1 * i as f64, -0.3, 1.0 / 3.0),
                    Vector3::new(0.01 * i as f64, 0.2, -0.7),
                ),
            })
            .collect();
        let traj = Trajectory::new(poses);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.txt");
        write_tum(&path, &traj).unwrap();
        let back = read_tum(&path).unwrap();
        assert_eq!(back.len(), 5);
        for (a, b) in traj.poses.iter().zip(&back.poses) {
            assert_eq!(a.timestamp, b.timestamp);
            assert!(
                (a.world_from_cam.translation.vector - b.world_from_cam.translation.vector).norm()
                    < 1e-15
            );
            assert!(
                a.world_from_cam
                    .rotation
                    .angle_to(&b.world_from_cam.rotation)
                    < 1e-12
            );
        }
    }

    #[test]
    fn comments_and_blank_lines_are_skipped() {
        let t = parse_tum(
            "# c\n\n1 0 0 0 0 0 0 1\n  # x\n2 1 2 3 0 0 0 2\n",
            Path::new("x"),
        )
        .unwrap();
        assert_eq!(t.len(), 2);
        // The quaternion is normalised.
        assert!((t.poses[1].world_from_cam.rotation.quaternion().w - 1.0).abs() < 1e-15);
        assert_eq!(t.poses[1].position(), nalgebra::Point3::new(1.0, 2.0, 3.0));
    }

    #[test]
    fn errors_name_file_and_line() {
        let e = parse_tum("1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n", Path::new("traj.txt")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "traj.txt:2: expected 8 values `timestamp tx ty tz qx qy qz qw`, found 7"
        );
        let e = parse_tum("1 0 0 zero 0 0 0 1\n", Path::new("traj.txt")).unwrap_err();
        assert!(e.to_string().starts_with("traj.txt:1: `zero`"));
        let e = parse_tum("1 0 0 0 0 0 0 0\n", Path::new("traj.txt")).unwrap_err();
        assert!(e.to_string().contains("zero quaternion"));
    }

    #[test]
    #[ignore = "needs real data in ../shared/data or $RDH_DATA_DIR"]
    fn reads_the_real_7scenes_groundtruth() {
        let path = crate::real_data::require_shared_data_dir().join("7scenes-50/groundtruth.txt");
        let t = read_tum(&path).unwrap();
        assert_eq!(t.len(), 50);
        assert!(t.path_length() > 0.01);
    }
}
