//! KITTI odometry pose files: one pose per line, the first three rows of the 4x4
//! camera-to-world matrix in row-major order (`r11 r12 r13 tx r21 r22 r23 ty r31 r32 r33 tz`),
//! metres, no timestamps. The times live in a separate file of one time in seconds per line,
//! as the odometry benchmark's `times.txt`; both are matched by line order. evo reads and writes
//! the pose layout (`evo_traj kitti`, `--save_as_kitti`).
//!
//! The benchmark's own tools read the pose file with a fixed 12-number scan, so a written file
//! has no comment line; on reading, `#` lines and blank lines are skipped (evo skips them too).
//! The rotation block is projected onto SO(3) when read, since files printed with few digits
//! (the benchmark's ground truth has 7 significant ones) are not exactly orthonormal.

use crate::atomic::write_atomic;
use crate::calibration::nearest_rotation;
use crate::error::{CoreError, Result};
use crate::pose::{Pose, StampedPose, Trajectory};
use crate::text_lines::{data_lines, parse_error};
use nalgebra::{Matrix3, Translation3, UnitQuaternion};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Where the times of a KITTI pose file come from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KittiTimes<'a> {
    /// A times file, one time in seconds per line, as many lines as poses.
    File(&'a Path),
    /// Pose `i` is at `i / rate` seconds (rate 1: the line index).
    Rate(f64),
}

/// Parse the text of a KITTI pose file; `path` only names the source in errors.
pub fn parse_kitti_poses(text: &str, path: &Path) -> Result<Vec<Pose>> {
    let mut poses = Vec::new();
    for (line, content) in data_lines(text) {
        let bad = |message: String| parse_error(path, line, message);
        let values: Vec<f64> = content
            .split_whitespace()
            .map(|s| {
                s.parse::<f64>()
                    .map_err(|_| bad(format!("`{s}` is not a number")))
            })
            .collect::<Result<_>>()?;
        if values.len() != 12 {
            return Err(bad(format!(
                "expected 12 values (the rows of a 3x4 camera-to-world matrix [R|t]), found {}",
                values.len()
            )));
        }
        if values.iter().any(|v| !v.is_finite()) {
            return Err(bad("a value is not finite".into()));
        }
        let v = |r: usize, c: usize| values[4 * r + c];
        let m = Matrix3::from_fn(v);
        let rotation = nearest_rotation(&m)
            .ok_or_else(|| bad("the 3x3 block is not a rotation matrix".into()))?;
        poses.push(Pose::from_parts(
            Translation3::new(v(0, 3), v(1, 3), v(2, 3)),
            UnitQuaternion::from_rotation_matrix(&rotation),
        ));
    }
    Ok(poses)
}

/// Parse the text of a times file (one time in seconds per line).
pub fn parse_times(text: &str, path: &Path) -> Result<Vec<f64>> {
    data_lines(text)
        .map(|(line, content)| {
            content
                .parse::<f64>()
                .ok()
                .filter(|t| t.is_finite())
                .ok_or_else(|| {
                    parse_error(path, line, format!("`{content}` is not a time in seconds"))
                })
        })
        .collect()
}

/// Read a KITTI pose file, its times from `times`.
pub fn read_kitti(path: &Path, times: KittiTimes<'_>) -> Result<Trajectory> {
    let text = std::fs::read_to_string(path).map_err(|e| CoreError::io(path, e))?;
    let poses = parse_kitti_poses(&text, path)?;
    let stamps = match times {
        KittiTimes::File(times_path) => {
            let text =
                std::fs::read_to_string(times_path).map_err(|e| CoreError::io(times_path, e))?;
            let stamps = parse_times(&text, times_path)?;
            if stamps.len() != poses.len() {
                return Err(CoreError::Sequence {
                    path: times_path.to_path_buf(),
                    message: format!(
                        "has {} times, but {} has {} poses (one time per pose, in line order)",
                        stamps.len(),
                        path.display(),
                        poses.len()
                    ),
                });
            }
            stamps
        }
        KittiTimes::Rate(rate) => {
            if !(rate.is_finite() && rate > 0.0) {
                return Err(CoreError::Invalid(format!(
                    "a KITTI pose rate must be a positive number of poses per second, not {rate}"
                )));
            }
            (0..poses.len()).map(|i| i as f64 / rate).collect()
        }
    };
    Ok(Trajectory::new(
        stamps
            .into_iter()
            .zip(poses)
            .map(|(timestamp, world_from_cam)| StampedPose {
                timestamp,
                world_from_cam,
            })
            .collect(),
    ))
}

/// Format the poses of a trajectory as KITTI text (the times are left out: see
/// [`format_times`]). Numbers use the shortest form that reads back exactly.
pub fn format_kitti(trajectory: &Trajectory) -> String {
    let mut out = String::new();
    for p in &trajectory.poses {
        let r = p.world_from_cam.rotation.to_rotation_matrix();
        let t = p.world_from_cam.translation.vector;
        let rows: Vec<String> = (0..3)
            .map(|i| format!("{} {} {} {}", r[(i, 0)], r[(i, 1)], r[(i, 2)], t[i]))
            .collect();
        let _ = writeln!(out, "{}", rows.join(" "));
    }
    out
}

/// The times of a trajectory, one per line, as a KITTI times file.
pub fn format_times(trajectory: &Trajectory) -> String {
    let mut out = String::new();
    for p in &trajectory.poses {
        let _ = writeln!(out, "{}", p.timestamp);
    }
    out
}

/// The times file written beside a KITTI pose file: `poses.txt` -> `poses.times.txt`,
/// `CameraTrajectory.kitti.txt` -> `CameraTrajectory.kitti.times.txt`.
pub fn times_path(poses_path: &Path) -> PathBuf {
    let stem = poses_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    poses_path.with_file_name(format!("{stem}.times.txt"))
}

/// Write a trajectory atomically as a KITTI pose file at `path` and its times at
/// [`times_path`]`(path)`; returns the times file's path.
pub fn write_kitti(path: &Path, trajectory: &Trajectory) -> Result<PathBuf> {
    let times = times_path(path);
    write_atomic(path, format_kitti(trajectory).as_bytes())?;
    write_atomic(&times, format_times(trajectory).as_bytes())?;
    Ok(times)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::rotation_angle_between;
    use nalgebra::Vector3;

    fn trajectory() -> Trajectory {
        Trajectory::new(
            (0..6)
                .map(|i| StampedPose {
                    timestamp: 1305031102.175304 + i as f64 / 30.0,
                    world_from_cam: Pose::new(
                        Vector3::new(0.1 * i as f64, -0.3, 1.0 / 3.0),
                        // Up to a half turn, where the quaternion's w changes sign.
                        Vector3::new(0.0, 0.0, std::f64::consts::PI * i as f64 / 5.0),
                    ),
                })
                .collect(),
        )
    }

    #[test]
    fn round_trip_keeps_poses_and_times() {
        let traj = trajectory();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("poses.txt");
        let times = write_kitti(&path, &traj).unwrap();
        assert_eq!(times, dir.path().join("poses.times.txt"));
        let back = read_kitti(&path, KittiTimes::File(&times)).unwrap();
        assert_eq!(back.len(), traj.len());
        for (a, b) in traj.poses.iter().zip(&back.poses) {
            assert_eq!(a.timestamp, b.timestamp);
            let dt = a.world_from_cam.translation.vector - b.world_from_cam.translation.vector;
            assert!(dt.norm() < 1e-15, "{}", dt.norm());
            let angle = rotation_angle_between(&a.world_from_cam, &b.world_from_cam);
            assert!(angle < 1e-15, "{angle}");
        }
        let by_rate = read_kitti(&path, KittiTimes::Rate(10.0)).unwrap();
        assert_eq!(by_rate.poses[3].timestamp, 0.3);
    }

    #[test]
    fn the_layout_is_row_major_camera_to_world() {
        // Camera 2 m along world x, turned 90 degrees about z: its x axis is the world's y.
        let pose = Pose::new(
            Vector3::new(2.0, 0.0, 0.0),
            Vector3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
        );
        let text = format_kitti(&Trajectory::new(vec![StampedPose {
            timestamp: 0.0,
            world_from_cam: pose,
        }]));
        let v: Vec<f64> = text
            .split_whitespace()
            .map(|s| s.parse().unwrap())
            .collect();
        let want = [0.0, -1.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        for (a, b) in v.iter().zip(want) {
            assert!((a - b).abs() < 1e-15, "{text}");
        }
        assert!(
            !text.contains('#'),
            "the benchmark's scanner takes no comment"
        );
    }

    #[test]
    fn errors_name_file_and_line() {
        let p = Path::new("poses.txt");
        let e = parse_kitti_poses("1 0 0 0 0 1 0 0 0 0 1 0\n\n1 0 0 0\n", p).unwrap_err();
        assert_eq!(
            e.to_string(),
            "poses.txt:3: expected 12 values (the rows of a 3x4 camera-to-world matrix [R|t]), \
             found 4"
        );
        let e = parse_kitti_poses("1 0 0 0 0 1 0 x 0 0 1 0\n", p).unwrap_err();
        assert_eq!(e.to_string(), "poses.txt:1: `x` is not a number");
        let e = parse_kitti_poses("2 0 0 0 0 1 0 0 0 0 1 0\n", p).unwrap_err();
        assert!(e.to_string().contains("not a rotation"), "{e}");
        // Entries whose SVD overflows are not a rotation either.
        let huge = "1e308 -1e308 1e308 0 1e308 1e308 -1e308 0 1e308 1e308 1e308 0\n";
        let e = parse_kitti_poses(huge, p).unwrap_err();
        assert!(e.to_string().contains("not a rotation"), "{e}");
        let e = parse_kitti_poses("1 0 0 0 0 1 0 nan 0 0 1 0\n", p).unwrap_err();
        assert!(e.to_string().contains("not finite"), "{e}");
        let e = parse_times("0.1\nsoon\n", Path::new("times.txt")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "times.txt:2: `soon` is not a time in seconds"
        );
    }

    #[test]
    fn times_and_poses_must_pair_up() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.txt");
        write_kitti(&path, &trajectory()).unwrap();
        let times = dir.path().join("short.txt");
        std::fs::write(&times, "0\n1\n").unwrap();
        let e = read_kitti(&path, KittiTimes::File(&times))
            .unwrap_err()
            .to_string();
        assert!(e.contains("short.txt") && e.contains("2 times") && e.contains("6 poses"));
        assert!(read_kitti(&path, KittiTimes::Rate(0.0)).is_err());
    }

    #[test]
    fn slightly_non_orthonormal_rotations_are_projected() {
        // The benchmark's ground truth prints 7 significant digits.
        let text = "9.999978e-01 5.272628e-04 -2.066935e-03 -4.690294e-02 -5.296506e-04 \
                    9.999992e-01 -1.154865e-03 -2.839928e-02 2.066324e-03 1.155958e-03 \
                    9.999971e-01 8.586941e-01\n";
        let poses = parse_kitti_poses(text, Path::new("00.txt")).unwrap();
        let r = poses[0].rotation.to_rotation_matrix().into_inner();
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
        assert!((poses[0].translation.vector.z - 0.8586941).abs() < 1e-15);
    }
}
