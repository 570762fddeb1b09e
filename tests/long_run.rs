//! Cost of long runs on real frames: the 50 real 7-Scenes frames played forth and back
//! (0..49, 48..0, 1..49, ...) make a long sequence that keeps revisiting one place, where every
//! keyframe ever made sees what the camera sees. Every frame must be tracked accurately, every
//! local bundle adjustment reported in run.json, and `rdhslam bench-length` must report the
//! run per length.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

mod common;

use common::{ate, rdhslam, run_json};
use rdhslam::core::real_data::require_shared_data_dir;
use std::path::Path;

/// Frames of the forth-and-back sequence.
const FRAMES: usize = 200;

fn list(path: &Path) -> Vec<(f64, String)> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let mut it = l.split_whitespace();
            let t = it.next().unwrap().parse().unwrap();
            (t, it.next().unwrap().to_owned())
        })
        .collect()
}

/// Write the forth-and-back sequence of `src` into `dst` (image links, lists, ground truth).
fn forth_and_back(src: &Path, dst: &Path, frames: usize) {
    let rgb = list(&src.join("rgb.txt"));
    let depth = list(&src.join("depth.txt"));
    let gt: Vec<String> = std::fs::read_to_string(src.join("groundtruth.txt"))
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(str::to_owned)
        .collect();
    assert_eq!(rgb.len(), depth.len());
    assert_eq!(gt.len(), depth.len());
    std::fs::create_dir_all(dst.join("rgb")).unwrap();
    std::fs::create_dir_all(dst.join("depth")).unwrap();
    let (mut rgb_txt, mut depth_txt, mut gt_txt) = (String::new(), String::new(), String::new());
    let n = depth.len() as i64;
    let (mut i, mut step) = (0i64, 1i64);
    for k in 0..frames {
        let t = k as f64 / 30.0;
        let src_i = i as usize;
        for (name, entries, txt) in [
            ("rgb", &rgb, &mut rgb_txt),
            ("depth", &depth, &mut depth_txt),
        ] {
            let rel = format!("{name}/{k:06}.png");
            std::os::unix::fs::symlink(
                std::fs::canonicalize(src.join(&entries[src_i].1)).unwrap(),
                dst.join(&rel),
            )
            .unwrap();
            txt.push_str(&format!("{t:.6} {rel}\n"));
        }
        let pose: Vec<&str> = gt[src_i].split_whitespace().skip(1).collect();
        gt_txt.push_str(&format!("{t:.6} {}\n", pose.join(" ")));
        if i + step >= n || i + step < 0 {
            step = -step;
        }
        i += step;
    }
    std::fs::write(dst.join("rgb.txt"), rgb_txt).unwrap();
    std::fs::write(dst.join("depth.txt"), depth_txt).unwrap();
    std::fs::write(dst.join("groundtruth.txt"), gt_txt).unwrap();
}

#[test]
#[ignore = "needs real data in ../shared/data or $RDH_DATA_DIR"]
fn revisiting_one_place_stays_accurate_and_is_reported() {
    let src = require_shared_data_dir().join("7scenes-50");
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("forth_and_back");
    forth_and_back(&src, &seq, FRAMES);
    let calib = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/7scenes_calibration.yaml");
    let out = dir.path().join("run");
    rdhslam(&[
        "run",
        seq.to_str().unwrap(),
        out.to_str().unwrap(),
        "--calibration",
        calib.to_str().unwrap(),
        "--no-thermal-mask",
        "--deterministic",
        "--no-map",
        "-q",
    ]);
    let j = run_json(&out);
    let (rmse, n) = ate(&seq, &out);
    let ba = &j["local_ba"];
    let records = ba["records"].as_array().unwrap();
    println!(
        "forth and back, {FRAMES} frames: ATE {:.2} cm over {n} poses; keyframes made {}, kept \
         {}; local BA window median {} max {}, fixed max {}, observations max {}, mean {:.0} ms; \
         peak RSS {:.0} MB",
        rmse * 100.0,
        j["keyframes_created"],
        j["keyframes_in_map"],
        ba["window"]["median"],
        ba["window"]["max"],
        ba["fixed"]["max"],
        ba["observations"]["max"],
        ba["ms"]["mean"].as_f64().unwrap(),
        j["resources"]["peak_rss_mb"].as_f64().unwrap_or(f64::NAN),
    );
    assert_eq!(n, FRAMES, "every frame tracked");
    assert!(rmse <= 0.03, "ATE RMSE {rmse} m");
    assert!(!records.is_empty(), "no local bundle adjustment ran");
    let kept = j["keyframes_in_map"].as_u64().unwrap();
    let made = j["keyframes_created"].as_u64().unwrap();
    assert!(kept <= made);

    // The length benchmark reports each length from its own run.
    let bench = dir.path().join("bench");
    rdhslam(&[
        "bench-length",
        seq.to_str().unwrap(),
        bench.to_str().unwrap(),
        "--lengths",
        "40,80",
        "--modes",
        "deterministic",
        "--calibration",
        calib.to_str().unwrap(),
        "--no-thermal-mask",
    ]);
    let rows: Vec<serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(bench.join("bench_length.json")).unwrap())
            .unwrap();
    assert_eq!(rows.len(), 2);
    for (row, frames) in rows.iter().zip([40u64, 80]) {
        assert_eq!(row["frames"].as_u64().unwrap(), frames);
        assert_eq!(row["tracked"].as_u64().unwrap(), frames);
        assert!(row["ate_rmse_m"].as_f64().unwrap() <= 0.03, "{row}");
        assert!(row["keyframes_created"].as_u64().unwrap() >= 2, "{row}");
        assert!(row["peak_rss_mb"].as_f64().unwrap() > 10.0, "{row}");
    }
    let table = std::fs::read_to_string(bench.join("bench_length.md")).unwrap();
    assert_eq!(table.lines().count(), 4, "{table}");
}
