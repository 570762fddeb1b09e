//! End-to-end runs on radiometric (16-bit, °C) thermal sequences: the same synthetic
//! walking_xyz rendered with the 8-bit fixed-range camera and with a radiometric one, tracked
//! with each one's default band; and `rdhslam mask --thermal-only` on the radiometric images.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{ate, rdhslam, rendered, run_json, BIN};
use std::path::Path;
use std::process::Command;

const FRAMES: usize = 60;

fn run(seq: &Path, out: &Path) -> (f64, usize, f64) {
    rdhslam(&[
        "run",
        seq.to_str().unwrap(),
        out.to_str().unwrap(),
        "--deterministic",
        "--no-map",
        "-q",
    ]);
    let (rmse, n) = ate(seq, out);
    let frames = run_json(out)["per_frame"].as_array().unwrap().clone();
    let share = frames
        .iter()
        .map(|f| f["person_share"].as_f64().unwrap())
        .sum::<f64>()
        / frames.len() as f64;
    (rmse, n, share)
}

#[test]
fn radiometric_walking_xyz_tracks_like_the_8_bit_camera() {
    let dir = tempfile::tempdir().unwrap();
    let grey = rendered("walking_xyz", FRAMES, &["--room-temperature", "23"]);
    let radiometric = rendered(
        "walking_xyz",
        FRAMES,
        &["--room-temperature", "23", "--thermal", "radiometric16"],
    );
    let (a8, n8, p8) = run(&grey, &dir.path().join("run8"));
    let (a16, n16, p16) = run(&radiometric, &dir.path().join("run16"));
    println!(
        "walking_xyz (paper rig, room 23 °C, {FRAMES} frames): ATE 8-bit grey band {:.2} cm \
         ({n8} frames, person share {:.1} %), radiometric default °C band {:.2} cm ({n16} frames, \
         person share {:.1} %), ratio {:.3}",
        a8 * 100.0,
        p8 * 100.0,
        a16 * 100.0,
        p16 * 100.0,
        a16 / a8
    );
    assert_eq!((n8, n16), (FRAMES, FRAMES), "every frame tracked");
    assert!(a16 <= 1.10 * a8, "radiometric {a16} m vs 8-bit {a8} m");
    assert!(a16 <= 0.025, "radiometric ATE {a16} m");
}

#[test]
fn thermal_only_masks_radiometric_images_and_names_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered(
        "walking_xyz",
        3,
        &[
            "--thermal",
            "radiometric16",
            "--rig",
            "wide_thermal",
            "--fps",
            "1",
        ],
    );
    let out = dir.path().join("check");
    let calibration = seq.join("calibration.yaml");
    rdhslam(&[
        "mask",
        "--thermal-only",
        seq.join("thermal").to_str().unwrap(),
        out.to_str().unwrap(),
        "--calibration",
        calibration.to_str().unwrap(),
        "-q",
    ]);
    let summary = std::fs::read_to_string(out.join("summary.txt")).unwrap();
    let rows: Vec<&str> = summary.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(rows.len(), 3, "{summary}");
    let mut people = 0.0;
    for r in &rows {
        // `path person_pixels person_share components band...`: people are in view and the
        // band is the default one, low edge 3 K above a room near 22 °C.
        let f: Vec<&str> = r.split_whitespace().collect();
        people += f[2].parse::<f64>().unwrap();
        assert!(r.contains("-38.00 C (background"), "{r}");
    }
    let share = people / rows.len() as f64;
    println!(
        "thermal-only: person share {:.1} % per image",
        share * 100.0
    );
    assert!(share > 0.02 && share < 0.6, "{summary}");
    for sub in ["mask", "overlay", "histogram"] {
        assert_eq!(
            std::fs::read_dir(out.join(sub)).unwrap().count(),
            3,
            "{sub}"
        );
    }
    assert!(std::fs::metadata(out.join("histogram.png")).unwrap().len() > 5000);
    // 16-bit images without a unit are refused, naming the image.
    let bad = Command::new(BIN)
        .args([
            "mask",
            "--thermal-only",
            seq.join("thermal").to_str().unwrap(),
            dir.path().join("bad").to_str().unwrap(),
            "-q",
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(e.contains("thermal/") && e.contains("no unit"), "{e}");
    // A band with low >= high names the flag.
    let bad = Command::new(BIN)
        .args([
            "mask",
            "--thermal-only",
            seq.join("thermal").to_str().unwrap(),
            dir.path().join("bad2").to_str().unwrap(),
            "--kelvin-per-count",
            "0.01",
            "--temperature-band",
            "38,25",
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && e.contains("--temperature-band"),
        "{e}"
    );
}
