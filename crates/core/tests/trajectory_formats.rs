//! The KITTI and EuRoC readers and writers against evo, on the committed files of
//! `fixtures/formats/` (made by `make_formats_reference.py`, which runs rdhslam's writers and the
//! evo command-line tools; evo is not needed here).
//!
//! - rdhslam's writers still produce the exact bytes evo read, so evo's reading holds today;
//! - evo reads those KITTI and EuRoC files as the poses of the TUM trajectory they came from;
//! - rdhslam's readers read files other writers made: evo's KITTI writer, and the 17-column
//!   EuRoC ground-truth layout written by Python's csv module.
//!
//! evo's outputs are parsed here by splitting numbers, not by the readers under test.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

use nalgebra::{Matrix3, Matrix4, Quaternion, UnitQuaternion, Vector3};
use rdh_core::euroc::{format_euroc, read_euroc};
use rdh_core::kitti::{format_kitti, format_times, read_kitti, KittiTimes};
use rdh_core::pose::{rotation_angle_between, Pose, Trajectory};
use rdh_core::tum::read_tum;
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/formats")
        .join(name)
}

fn text(name: &str) -> String {
    std::fs::read_to_string(fixture(name)).unwrap()
}

/// Rows of whitespace-separated numbers, `#` lines skipped.
fn numbers(name: &str) -> Vec<Vec<f64>> {
    text(name)
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect()
}

/// Poses of a TUM file evo wrote (`t x y z qx qy qz qw`, quaternion as evo kept it).
fn evo_tum(name: &str) -> Vec<(f64, Pose)> {
    numbers(name)
        .iter()
        .map(|r| {
            assert_eq!(r.len(), 8);
            let q = Quaternion::new(r[7], r[4], r[5], r[6]);
            let pose = Pose::from_parts(
                Vector3::new(r[1], r[2], r[3]).into(),
                UnitQuaternion::from_quaternion(q),
            );
            (r[0], pose)
        })
        .collect()
}

/// The 4x4 matrices of a KITTI file evo wrote.
fn evo_kitti(name: &str) -> Vec<Matrix4<f64>> {
    numbers(name)
        .iter()
        .map(|r| {
            assert_eq!(r.len(), 12);
            let mut m = Matrix4::identity();
            for i in 0..3 {
                for j in 0..4 {
                    m[(i, j)] = r[4 * i + j];
                }
            }
            m
        })
        .collect()
}

fn reference() -> Trajectory {
    let t = read_tum(&fixture("trajectory.tum.txt")).unwrap();
    assert_eq!(t.len(), 60);
    t
}

/// Largest translation [m] and rotation [rad] difference between two pose lists.
fn largest_differences(a: &[Pose], b: &[Pose]) -> (f64, f64) {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).fold((0.0f64, 0.0f64), |(dt, dr), (p, q)| {
        (
            dt.max((p.translation.vector - q.translation.vector).norm()),
            dr.max(rotation_angle_between(p, q)),
        )
    })
}

fn poses(t: &Trajectory) -> Vec<Pose> {
    t.poses.iter().map(|p| p.world_from_cam).collect()
}

#[test]
fn writers_still_write_the_files_evo_read() {
    let traj = reference();
    assert_eq!(format_kitti(&traj), text("ours.kitti.txt"));
    assert_eq!(format_times(&traj), text("ours.kitti.times.txt"));
    assert_eq!(format_euroc(&traj).unwrap(), text("ours.euroc.csv"));
}

#[test]
fn evo_reads_our_kitti_and_euroc_files_as_the_tum_poses() {
    let traj = reference();
    // EuRoC, saved by evo as TUM.
    let euroc = evo_tum("ours.euroc.evo.tum");
    let (dt, dr) = largest_differences(
        &poses(&traj),
        &euroc.iter().map(|(_, p)| *p).collect::<Vec<_>>(),
    );
    println!("EuRoC read by evo: {dt:.3e} m, {dr:.3e} rad");
    assert!(dt < 1e-9 && dr < 1e-9, "{dt} m, {dr} rad");
    // evo turns nanoseconds into seconds through a double of about 1.3e18, whose spacing is
    // 256 ns; the TUM times have microseconds.
    let dtime = traj
        .poses
        .iter()
        .zip(&euroc)
        .map(|(p, (t, _))| (p.timestamp - t).abs())
        .fold(0.0, f64::max);
    println!("EuRoC times read by evo: {dtime:.3e} s");
    assert!(dtime < 1e-6, "{dtime} s");
    // KITTI, read and rewritten by evo.
    let kitti = evo_kitti("ours.kitti.evo.kitti");
    let mut worst = (0.0f64, 0.0f64);
    for (p, m) in traj.poses.iter().zip(&kitti) {
        let want = p.world_from_cam.to_homogeneous();
        worst.0 = worst
            .0
            .max((want.fixed_view::<3, 1>(0, 3) - m.fixed_view::<3, 1>(0, 3)).norm());
        let r: Matrix3<f64> =
            want.fixed_view::<3, 3>(0, 0).transpose() * m.fixed_view::<3, 3>(0, 0);
        // For a rotation R: |R - I|_F = 2 sqrt(2) sin(angle / 2), accurate for small angles.
        worst.1 = worst.1.max((r - Matrix3::identity()).norm() / 2f64.sqrt());
    }
    println!("KITTI read by evo: {:.3e} m, {:.3e} rad", worst.0, worst.1);
    assert_eq!(kitti.len(), traj.len());
    assert!(worst.0 < 1e-9 && worst.1 < 1e-9, "{worst:?}");
}

#[test]
fn our_kitti_reader_reads_what_evo_wrote() {
    let traj = reference();
    let back = read_kitti(
        &fixture("evo_written.kitti"),
        KittiTimes::File(&fixture("ours.kitti.times.txt")),
    )
    .unwrap();
    assert_eq!(back.timestamps(), traj.timestamps());
    let (dt, dr) = largest_differences(&poses(&traj), &poses(&back));
    println!("evo's KITTI read by rdhslam: {dt:.3e} m, {dr:.3e} rad");
    assert!(dt < 1e-9 && dr < 1e-9, "{dt} m, {dr} rad");
}

#[test]
fn our_euroc_reader_reads_the_ground_truth_layout_as_evo_does() {
    let traj = reference();
    let ours = read_euroc(&fixture("foreign_euroc.csv")).unwrap();
    // Nanoseconds read exactly: the same doubles as the TUM file's six decimals.
    assert_eq!(ours.timestamps(), traj.timestamps());
    let evo: Vec<Pose> = evo_tum("foreign_euroc.evo.tum")
        .into_iter()
        .map(|(_, p)| p)
        .collect();
    let (dt, dr) = largest_differences(&poses(&ours), &evo);
    println!("EuRoC ground-truth layout, rdhslam vs evo: {dt:.3e} m, {dr:.3e} rad");
    assert!(dt < 1e-12 && dr < 1e-12, "{dt} m, {dr} rad");
    // The file has six decimals: half a unit of the last one in position, and about that in
    // each quaternion component.
    let (dt, dr) = largest_differences(&poses(&ours), &poses(&traj));
    println!("EuRoC ground-truth layout vs the TUM poses: {dt:.3e} m, {dr:.3e} rad");
    assert!(dt < 1e-6 && dr < 5e-6, "{dt} m, {dr} rad");
}
