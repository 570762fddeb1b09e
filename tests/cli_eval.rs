//! End-to-end tests of `rdhslam eval` and `rdhslam transform` through the real binary.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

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
