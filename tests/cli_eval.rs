//! End-to-end tests of `rdhslam eval` and `rdhslam transform` (world frames and format
//! conversions) through the real binary.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rdhslam(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rdhslam"))
        .args(args)
        .output()
        .expect("the rdhslam binary runs")
}

fn ok(args: &[&str]) -> String {
    let out = rdhslam(args);
    assert!(
        out.status.success(),
        "rdhslam {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Moved by a known rigid transform: ATE 0 after alignment. Shifted by a known 5 cm: ATE
/// exactly 5 cm without alignment, and the comparison reports the same difference.
fn check_known_transforms(gt: &Path) {
    let dir = tempfile::tempdir().unwrap();
    let moved = dir.path().join("moved.txt");
    let offset = dir.path().join("offset.txt");
    ok(&[
        "transform",
        s(gt),
        s(&moved),
        "--translation",
        "1.5,-2,0.7",
        "--rotation-deg",
        "30,-20,75",
    ]);
    ok(&[
        "transform",
        s(gt),
        s(&offset),
        "--translation",
        "0.03,0.04,0",
    ]);

    let aligned_dir = dir.path().join("aligned");
    let table = ok(&[
        "eval",
        "--gt",
        s(gt),
        "--est",
        s(&moved),
        "-a",
        "--out",
        s(&aligned_dir),
    ]);
    assert!(table.contains("ATE rmse"), "{table}");
    let report = json(&aligned_dir.join("eval.json"));
    let stats = &report["estimate"]["ape"]["stats"];
    assert!(stats["rmse"].as_f64().unwrap() <= 1e-6, "{stats}");
    assert!(stats["max"].as_f64().unwrap() <= 1e-6, "{stats}");
    // Without alignment the moved copy is metres away.
    let raw_dir = dir.path().join("raw");
    ok(&[
        "eval",
        "--gt",
        s(gt),
        "--est",
        s(&moved),
        "--out",
        s(&raw_dir),
        "--no-plot",
    ]);
    assert!(
        json(&raw_dir.join("eval.json"))["estimate"]["ape"]["stats"]["rmse"]
            .as_f64()
            .unwrap()
            > 1.0
    );
    assert!(!raw_dir.join("eval.png").exists());

    let offset_dir = dir.path().join("offset");
    ok(&[
        "eval",
        "--gt",
        s(gt),
        "--est",
        s(&offset),
        "--compare",
        s(gt),
        "--out",
        s(&offset_dir),
    ]);
    let report = json(&offset_dir.join("eval.json"));
    for key in ["rmse", "mean", "median", "min", "max"] {
        let v = report["estimate"]["ape"]["stats"][key].as_f64().unwrap();
        assert!((v - 0.05).abs() < 1e-9, "{key} = {v}");
    }
    assert!(report["other"]["ape"]["stats"]["max"].as_f64().unwrap() < 1e-12);
    let diff = &report["difference"];
    assert!(
        (diff["max"].as_f64().unwrap() - 0.05).abs() < 1e-9,
        "{diff}"
    );
    assert!((diff["rms"].as_f64().unwrap() - 0.05).abs() < 1e-9);
    // RPE with a constant offset is zero.
    assert!(report["estimate"]["rpe"]["stats"]["rmse"].as_f64().unwrap() < 1e-9);

    let png = image::open(offset_dir.join("eval.png"))
        .unwrap()
        .into_rgb8();
    assert_eq!(png.dimensions(), (1600, 720));
    let drawn = png.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(drawn > 20_000, "only {drawn} non-white pixels");
}

fn fixture_groundtruth() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/eval/tests/fixtures/7scenes_gt.txt")
}

#[test]
fn known_transforms_on_the_committed_7scenes_trajectory() {
    check_known_transforms(&fixture_groundtruth());
}

#[test]
#[ignore = "needs real data in ../shared/data or $RDH_DATA_DIR"]
fn known_transforms_on_the_real_7scenes_groundtruth() {
    let gt = rdhslam::core::real_data::require_shared_data_dir().join("7scenes-50/groundtruth.txt");
    check_known_transforms(&gt);
}

#[test]
fn bad_input_fails_with_a_message_naming_it() {
    let out = rdhslam(&[
        "eval",
        "--gt",
        "/no/such/gt.txt",
        "--est",
        "/no/such/est.txt",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/no/such/gt.txt"), "{err}");

    let dir = tempfile::tempdir().unwrap();
    let broken = dir.path().join("broken.txt");
    std::fs::write(&broken, "0 0 0 0 0 0 0 1\n1 0 0 x 0 0 0 1\n").unwrap();
    let gt = fixture_groundtruth();
    let out = rdhslam(&["eval", "--gt", s(&gt), "--est", s(&broken)]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("broken.txt:2"), "{err}");

    // Timestamps that never match: a clear association error, not a panic.
    let shifted = dir.path().join("shifted.txt");
    ok(&["transform", s(&gt), s(&shifted), "--time-offset", "1000"]);
    let out = rdhslam(&["eval", "--gt", s(&gt), "--est", s(&shifted)]);
    assert_eq!(out.status.code(), Some(1));
    assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"));

    let out = rdhslam(&["transform", s(&gt), s(&shifted), "--translation", "1,2"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--translation"));
}

fn largest_differences(a: &Path, b: &Path) -> (f64, f64) {
    use rdhslam::core::tum::read_tum;
    common::largest_pose_differences(&read_tum(a).unwrap(), &read_tum(b).unwrap())
}

/// TUM -> KITTI -> EuRoC -> TUM gives the poses and times back; formats are told from the
/// names, and a KITTI file's times from the file written beside it.
#[test]
fn transform_converts_between_tum_kitti_and_euroc() {
    let dir = tempfile::tempdir().unwrap();
    let gt = fixture_groundtruth();
    let kitti = dir.path().join("gt.kitti.txt");
    let euroc = dir.path().join("gt.csv");
    let back = dir.path().join("back.txt");
    let said = ok(&["transform", s(&gt), s(&kitti)]);
    assert!(said.contains("tum -> kitti"), "{said}");
    assert!(dir.path().join("gt.kitti.times.txt").exists());
    let out = rdhslam(&["transform", s(&kitti), s(&euroc)]);
    assert!(out.status.success());
    let note = String::from_utf8_lossy(&out.stderr);
    assert!(note.contains("gt.kitti.times.txt"), "{note}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("kitti -> euroc"));
    ok(&["transform", s(&euroc), s(&back)]);
    let (dt, dr) = largest_differences(&gt, &back);
    assert!(dt < 1e-15 && dr < 1e-15, "{dt} m, {dr} rad");

    // The same through named formats and a change of world frame on the way.
    let moved_kitti = dir.path().join("moved.data");
    let moved = dir.path().join("moved.txt");
    let moved_direct = dir.path().join("moved_direct.txt");
    let frame = ["--translation", "1,-2,0.5", "--rotation-deg", "10,20,-30"];
    ok(&[
        &["transform", s(&gt), s(&moved_kitti), "--to", "kitti"][..],
        &frame,
    ]
    .concat());
    let times = dir.path().join("moved.times.txt");
    ok(&[
        "transform",
        s(&moved_kitti),
        s(&moved),
        "--from",
        "kitti",
        "--times",
        s(&times),
    ]);
    ok(&[&["transform", s(&gt), s(&moved_direct)][..], &frame].concat());
    let (dt, dr) = largest_differences(&moved_direct, &moved);
    assert!(dt < 1e-14 && dr < 1e-14, "{dt} m, {dr} rad");
}

#[test]
fn kitti_times_and_undetectable_formats() {
    let dir = tempfile::tempdir().unwrap();
    let poses = dir.path().join("poses.txt");
    std::fs::write(&poses, "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 1 0 1 0 0 0 0 1 0\n").unwrap();
    // No times anywhere: the line index, said on stderr.
    let out_tum = dir.path().join("out.txt");
    let out = rdhslam(&["transform", s(&poses), s(&out_tum)]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("pose i is at i seconds"));
    let read = |p: &Path| rdhslam::core::tum::read_tum(p).unwrap();
    let t = read(&out_tum);
    assert_eq!(t.timestamps(), [0.0, 1.0]);
    assert_eq!(t.poses[1].position(), nalgebra::Point3::new(1.0, 0.0, 0.0));
    ok(&["transform", s(&poses), s(&out_tum), "--rate", "10"]);
    assert_eq!(read(&out_tum).timestamps(), [0.0, 0.1]);
    // A times file of another length.
    let times = dir.path().join("t.txt");
    std::fs::write(&times, "0.0\n").unwrap();
    let out = rdhslam(&["transform", s(&poses), s(&out_tum), "--times", s(&times)]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("t.txt") && err.contains("1 times"), "{err}");
    // --times for a TUM input is refused.
    let gt = fixture_groundtruth();
    let out = rdhslam(&["transform", s(&gt), s(&out_tum), "--times", s(&times)]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("read as tum"));
    // Neither 8 nor 12 numbers: the format must be named.
    let odd = dir.path().join("odd.txt");
    std::fs::write(&odd, "1 2 3 4\n").unwrap();
    let out = rdhslam(&["transform", s(&odd), s(&out_tum)]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("odd.txt:1: cannot tell") && err.contains("--from"),
        "{err}"
    );
    // A bad EuRoC line is named.
    let csv = dir.path().join("bad.csv");
    std::fs::write(&csv, "#h\n1,0,0,0,1,0,0,0\n2,0,0\n").unwrap();
    let out = rdhslam(&["transform", s(&csv), s(&out_tum)]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.csv:3: expected at least 8"));
}
