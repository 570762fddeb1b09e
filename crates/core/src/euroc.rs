//! EuRoC MAV trajectory CSV, the layout of the dataset's ground truth
//! (`mav0/state_groundtruth_estimate0/data.csv`): a `#` header line, then per pose
//! `timestamp [ns],p_x,p_y,p_z [m],q_w,q_x,q_y,q_z`, comma-separated, camera-to-world (in the
//! dataset: body-to-world). The ground truth's further columns (velocity, gyroscope and
//! accelerometer biases) are ignored on reading; evo reads the same first eight
//! (`evo_traj euroc`).
//!
//! Timestamps are integer nanoseconds. Seconds are converted through their shortest decimal
//! form rather than by multiplying by 1e9, so a time given to the nanosecond (a TUM time has six
//! decimals) becomes exactly its nanosecond count, and reading it back gives the same double.

use crate::atomic::write_atomic;
use crate::error::{CoreError, Result};
use crate::pose::{pose_from_tum, StampedPose, Trajectory};
use crate::text_lines::{data_lines, parse_error};
use std::fmt::Write as _;
use std::path::Path;

/// The header line written at the top of a file, EuRoC's own column names.
pub const HEADER: &str = "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],\
                          q_RS_x [],q_RS_y [],q_RS_z []";

/// Nanoseconds of a time in seconds, rounded to the nearest nanosecond; `None` when it is not
/// finite or beyond 10^20 s.
pub fn seconds_to_ns(seconds: f64) -> Option<i128> {
    if !seconds.is_finite() || seconds.abs() >= 1e20 {
        return None;
    }
    // Display never uses an exponent: digits, optionally a point and more digits.
    let text = format!("{}", seconds.abs());
    let (int, frac) = text.split_once('.').unwrap_or((&text, ""));
    let int: i128 = int.parse().ok()?;
    let mut digits: Vec<u8> = frac.bytes().map(|b| b - b'0').collect();
    let round_up = digits.get(9).is_some_and(|d| *d >= 5);
    digits.resize(9, 0);
    let frac_ns = digits
        .iter()
        .fold(0i128, |acc, d| acc * 10 + i128::from(*d));
    let ns = int * 1_000_000_000 + frac_ns + i128::from(round_up);
    Some(if seconds < 0.0 { -ns } else { ns })
}

/// The time in seconds of a nanosecond count: the double nearest to it.
pub fn ns_to_seconds(ns: i128) -> f64 {
    let sign = if ns < 0 { "-" } else { "" };
    let ns = ns.unsigned_abs();
    let text = format!("{sign}{}.{:09}", ns / 1_000_000_000, ns % 1_000_000_000);
    text.parse().unwrap_or(f64::NAN)
}

/// Parse the text of a EuRoC CSV trajectory; `path` only names the source in errors.
pub fn parse_euroc(text: &str, path: &Path) -> Result<Trajectory> {
    let mut poses = Vec::new();
    for (number, line) in data_lines(text) {
        let bad = |message: String| parse_error(path, number, message);
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() < 8 {
            let hint = if fields.len() == 1 && line.split_whitespace().count() > 1 {
                " (the values are separated by spaces: a TUM or KITTI file?)"
            } else {
                ""
            };
            return Err(bad(format!(
                "expected at least 8 comma-separated values `timestamp [ns],px,py,pz,qw,qx,qy,qz`, \
                 found {}{hint}",
                fields.len()
            )));
        }
        let stamp = fields[0];
        let timestamp = match stamp.parse::<i128>() {
            Ok(ns) => ns_to_seconds(ns),
            // Some writers print the nanoseconds as a float (`1.4036e+18`).
            Err(_) => stamp
                .parse::<f64>()
                .map(|ns| ns / 1e9)
                .map_err(|_| bad(format!("`{stamp}` is not a timestamp in nanoseconds")))?,
        };
        if !timestamp.is_finite() {
            return Err(bad(format!("timestamp `{stamp}` is not finite")));
        }
        let mut v = [0.0; 7];
        for (slot, field) in v.iter_mut().zip(&fields[1..8]) {
            *slot = field
                .parse::<f64>()
                .map_err(|_| bad(format!("`{field}` is not a number")))?;
        }
        let world_from_cam = pose_from_tum([v[0], v[1], v[2]], [v[4], v[5], v[6], v[3]])
            .ok_or_else(|| bad("non-finite position or zero quaternion".into()))?;
        poses.push(StampedPose {
            timestamp,
            world_from_cam,
        });
    }
    Ok(Trajectory::new(poses))
}

/// Read a EuRoC CSV trajectory file.
pub fn read_euroc(path: &Path) -> Result<Trajectory> {
    let text = std::fs::read_to_string(path).map_err(|e| CoreError::io(path, e))?;
    parse_euroc(&text, path)
}

/// Format a trajectory as EuRoC CSV. Numbers use the shortest form that reads back exactly;
/// an error when a timestamp has no nanosecond count (beyond 10^20 s).
pub fn format_euroc(trajectory: &Trajectory) -> Result<String> {
    let mut out = format!("{HEADER}\n");
    for (i, p) in trajectory.poses.iter().enumerate() {
        let ns = seconds_to_ns(p.timestamp).ok_or_else(|| {
            CoreError::Invalid(format!(
                "pose {i}: timestamp {} s has no EuRoC nanosecond count",
                p.timestamp
            ))
        })?;
        let t = p.world_from_cam.translation.vector;
        let q = p.world_from_cam.rotation.quaternion();
        let _ = writeln!(
            out,
            "{ns},{},{},{},{},{},{},{}",
            t.x, t.y, t.z, q.w, q.i, q.j, q.k
        );
    }
    Ok(out)
}

/// Write a EuRoC CSV trajectory file atomically.
pub fn write_euroc(path: &Path, trajectory: &Trajectory) -> Result<()> {
    let text = format_euroc(trajectory).map_err(|e| match e {
        CoreError::Invalid(message) => CoreError::Sequence {
            path: path.to_path_buf(),
            message,
        },
        other => other,
    })?;
    write_atomic(path, text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::rotation_angle_between;
    use crate::pose::Pose;
    use nalgebra::Vector3;

    #[test]
    fn nanoseconds_are_exact_for_tum_times() {
        assert_eq!(seconds_to_ns(1305031102.175304), Some(1305031102175304000));
        assert_eq!(seconds_to_ns(0.0), Some(0));
        assert_eq!(seconds_to_ns(-1.5), Some(-1_500_000_000));
        assert_eq!(seconds_to_ns(1e-10), Some(0));
        assert_eq!(seconds_to_ns(6e-10), Some(1));
        assert_eq!(seconds_to_ns(0.9999999996), Some(1_000_000_000));
        assert_eq!(seconds_to_ns(f64::NAN), None);
        assert_eq!(seconds_to_ns(1e21), None);
        for t in [
            1305031102.175304,
            1_403_636_579.763_555_5,
            0.033,
            12.5,
            -3.25,
        ] {
            assert_eq!(ns_to_seconds(seconds_to_ns(t).unwrap()), t, "{t}");
        }
        assert_eq!(ns_to_seconds(1403636579763555584), 1_403_636_579.763_555_5);
    }

    #[test]
    fn round_trip_is_exact() {
        let traj = Trajectory::new(
            (0..5)
                .map(|i| StampedPose {
                    timestamp: 1403636579.763555 + i as f64 * 0.05,
                    world_from_cam: Pose::new(
                        Vector3::new(0.1 * i as f64, -0.3, 1.0 / 3.0),
                        Vector3::new(0.3, -0.2 * i as f64, 2.9),
                    ),
                })
                .collect(),
        );
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("data.csv");
        write_euroc(&path, &traj).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("#timestamp [ns],p_RS_R_x [m]"), "{text}");
        let back = read_euroc(&path).unwrap();
        assert_eq!(back.len(), 5);
        for (a, b) in traj.poses.iter().zip(&back.poses) {
            assert_eq!(a.timestamp, b.timestamp);
            let dt = a.world_from_cam.translation.vector - b.world_from_cam.translation.vector;
            assert!(dt.norm() < 1e-15, "{}", dt.norm());
            let angle = rotation_angle_between(&a.world_from_cam, &b.world_from_cam);
            assert!(angle < 1e-15, "{angle}");
        }
    }

    #[test]
    fn reads_the_ground_truth_layout_with_its_extra_columns() {
        // The first line of MH_01_easy's data.csv, columns as the dataset has them.
        let text = "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], \
                    q_RS_y [], q_RS_z [], v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], \
                    b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], b_w_RS_S_z [rad s^-1], \
                    b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]\n\
                    1403636580838555648,4.688319,-1.786938,0.783338,0.534108,-0.153029,-0.827383,\
                    -0.082152,-0.027876,0.033207,0.800006,-0.003172,0.021267,0.078502,-0.025266,\
                    0.136696,0.075593\n";
        let t = parse_euroc(text, Path::new("data.csv")).unwrap();
        assert_eq!(t.len(), 1);
        assert_eq!(t.poses[0].timestamp, 1_403_636_580.838_555_6);
        assert_eq!(
            t.poses[0].position(),
            nalgebra::Point3::new(4.688319, -1.786938, 0.783338)
        );
        let q = t.poses[0].world_from_cam.rotation;
        let want = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            0.534108, -0.153029, -0.827383, -0.082152,
        ));
        assert!(2.0 * (q.inverse() * want).imag().norm() < 1e-15);
    }

    #[test]
    fn errors_name_file_and_line() {
        let p = Path::new("data.csv");
        let e = parse_euroc("#h\n1,0,0,0,1,0,0\n", p).unwrap_err();
        assert_eq!(
            e.to_string(),
            "data.csv:2: expected at least 8 comma-separated values \
             `timestamp [ns],px,py,pz,qw,qx,qy,qz`, found 7"
        );
        let e = parse_euroc("1 0 0 0 0 0 0 1\n", p).unwrap_err();
        assert!(e.to_string().contains("a TUM or KITTI file?"), "{e}");
        let e = parse_euroc("soon,0,0,0,1,0,0,0\n", p).unwrap_err();
        assert_eq!(
            e.to_string(),
            "data.csv:1: `soon` is not a timestamp in nanoseconds"
        );
        let e = parse_euroc("1,0,0,0,0,0,0,0\n", p).unwrap_err();
        assert!(e.to_string().contains("zero quaternion"), "{e}");
        let e = parse_euroc("1,0,x,0,1,0,0,0\n", p).unwrap_err();
        assert_eq!(e.to_string(), "data.csv:1: `x` is not a number");
        let bad = Trajectory::new(vec![StampedPose {
            timestamp: 1e300,
            world_from_cam: Pose::identity(),
        }]);
        let e = write_euroc(Path::new("/nonexistent/out.csv"), &bad).unwrap_err();
        assert!(
            e.to_string().starts_with("/nonexistent/out.csv: pose 0"),
            "{e}"
        );
    }
}
