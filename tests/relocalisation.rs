//! Relocalisation end to end: a synthetic `static` sequence of 150 frames (at 10 fps, so the
//! camera covers 15 s of its path and the map has many keyframes) is re-cut into the tracked
//! frames, a stretch of blank frames (black colour, no depth: the camera sees nothing) and then
//! a sudden jump back to a stretch of the trajectory seen 7-9 s earlier, a place the path never
//! comes near again (its later frames are all more than 20 cm away). Tracking is
//! lost in the gap; once the scene is visible again it must be relocalised against the map
//! (place recognition with the shipped vocabulary) within 10 frames, by a keyframe of the place
//! returned to (near it in the ground truth, made long before the gap), and the recovered poses
//! must agree with the ground truth; in deterministic and in threaded mode.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::recut::recut;
use common::{rdhslam, rendered_for_one_test, run_json, se3_ape, BIN};
use rdhslam::core::tum::read_tum;
use std::path::Path;
use std::process::Command;

/// Frames rendered, at this rate.
const FRAMES: usize = 150;
const FPS: &str = "10";
/// The cut sequence: original frames 0..GAP, blank frames GAP..BACK, then a jump back to
/// original frames RETURN.
const GAP: usize = FRAMES;
const BACK: usize = GAP + 6;
const RETURN: std::ops::Range<usize> = 56..76;
/// The relocalising keyframe must be made from an original frame this long before the gap (not
/// a recent keyframe), and be nearer to the frame it relocalises (ground truth) than every
/// keyframe made after that: every keyframe from frame 106 on is more than 34 cm from all of
/// RETURN.
const LONG_AGO: usize = 60;

/// Run `cut` and check the recovery after the blank stretch (`plan` as given to `recut`).
fn check_relocalisation(
    seq: &Path,
    cut: &Path,
    out: &Path,
    plan: &[Option<usize>],
    stamps: &[f64],
    deterministic: bool,
) {
    let mut args = vec![
        "run",
        cut.to_str().unwrap(),
        out.to_str().unwrap(),
        "--no-map",
        "-q",
    ];
    if deterministic {
        args.push("--deterministic");
    }
    rdhslam(&args);
    let mode = if deterministic {
        "deterministic"
    } else {
        "threaded"
    };
    let run = run_json(out);
    let frames = run["per_frame"].as_array().unwrap();
    assert_eq!(frames.len(), plan.len());
    let state = |j: usize| frames[j]["slam"]["state"].as_str().unwrap().to_owned();
    assert!(
        (0..GAP).all(|j| state(j) == "Ok"),
        "the first stretch must be tracked"
    );
    assert!(
        (GAP..BACK).all(|j| state(j) != "Ok"),
        "blank frames cannot be tracked"
    );
    let recovered = (BACK..plan.len())
        .find(|&j| state(j) == "Ok")
        .expect("never relocalised");
    let method = frames[recovered]["slam"]["method"].as_str().unwrap();
    let candidates = frames[recovered]["slam"]["n_place_candidates"]
        .as_i64()
        .unwrap();
    // Keyframe ids count the keyframes in creation order: which original frame gave the pose.
    let keyframe_frames: Vec<usize> = (0..plan.len())
        .filter(|&j| frames[j]["slam"]["keyframe"].as_bool().unwrap())
        .collect();
    let kf = frames[recovered]["slam"]["relocalised_keyframe"]
        .as_i64()
        .unwrap();
    let kf_source = usize::try_from(kf)
        .ok()
        .and_then(|k| keyframe_frames.get(k))
        .and_then(|&j| plan[j]);
    // How far the relocalising keyframe's camera was from the recovered frame's (ground truth).
    let gt = read_tum(&seq.join("groundtruth.txt")).unwrap();
    let centre = |i: usize| gt.poses[i].world_from_cam.translation.vector;
    let distance_to_recovered =
        |k: usize| plan[recovered].map_or(f64::INFINITY, |f| (centre(k) - centre(f)).norm());
    let place_distance = kf_source.map_or(f64::INFINITY, distance_to_recovered);
    let recent_distance = keyframe_frames
        .iter()
        .filter_map(|&j| plan[j])
        .filter(|&k| k + LONG_AGO > GAP)
        .map(distance_to_recovered)
        .fold(f64::INFINITY, f64::min);
    // Everything from the recovery on stays tracked.
    let after_ok = (recovered..plan.len()).all(|j| state(j) == "Ok");

    // ATE of the whole run (SE(3)-aligned), and over the recovered frames alone.
    let r = se3_ape(cut, out);
    let t_back = stamps[BACK] - 1e-6;
    let late: Vec<f64> = r
        .errors
        .iter()
        .filter(|e| e.timestamp >= t_back)
        .map(|e| e.error)
        .collect();
    let late_rmse = (late.iter().map(|e| e * e).sum::<f64>() / late.len().max(1) as f64).sqrt();
    let late_max = late.iter().cloned().fold(0.0, f64::max);
    println!(
        "{mode}: relocalised at frame {recovered} ({} after the scene returned, method {method}, \
         {candidates} place candidates, by keyframe {kf} = original frame {kf_source:?}, {:.1} cm from the recovered view, the nearest recent keyframe {:.1} cm; \
         keyframes at original frames {:?}), {} keyframes; ATE all {:.2} cm over {} poses, recovered part {:.2} cm RMSE / {:.2} cm \
         max over {} poses",
        recovered - BACK,
        place_distance * 100.0,
        recent_distance * 100.0,
        keyframe_frames.iter().map(|&j| plan[j]).collect::<Vec<_>>(),
        run["keyframes_in_map"],
        r.stats.rmse * 100.0,
        r.num_associated,
        late_rmse * 100.0,
        late_max * 100.0,
        late.len()
    );
    assert!(
        recovered - BACK < 10,
        "recovered {} frames late",
        recovered - BACK
    );
    assert_eq!(method, "Relocalisation");
    assert!(candidates >= 1, "no place-recognition candidates");
    // A map of many keyframes (9 measured, most of them elsewhere on the path), and place
    // recognition found one of the place returned to: near it, and made long before the gap (the newest keyframes are elsewhere on the path). Only
    // the deterministic schedule fixes which keyframes exist: in threaded mode a busy local
    // mapping (a loaded machine) makes the tracker insert fewer of them.
    if deterministic {
        assert!(
            run["keyframes_in_map"].as_u64().unwrap() >= 8,
            "too small a map: {} keyframes",
            run["keyframes_in_map"]
        );
        assert!(
            place_distance < recent_distance,
            "relocalised by keyframe {kf} (original frame {kf_source:?}) {place_distance} m away, \
             a recent keyframe is {recent_distance} m away"
        );
    }
    assert!(
        kf_source.is_some_and(|i| i + LONG_AGO <= GAP),
        "relocalised by keyframe {kf} (original frame {kf_source:?}), a recent one"
    );
    assert!(after_ok, "tracking lost again after relocalising");
    assert!(
        late.len() >= plan.len() - recovered,
        "recovered poses missing from the ATE"
    );
    assert!(late_rmse <= 0.015, "recovered part ATE RMSE {late_rmse} m");
    assert!(r.stats.rmse <= 0.015, "ATE RMSE {} m", r.stats.rmse);
}

#[test]
fn lost_in_a_blank_stretch_then_jumped_back_relocalises_within_10_frames() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered_for_one_test(dir.path(), "static", FRAMES, &["--fps", FPS]);
    // Every frame, 6 blank frames, then original frames 56..76 again: a jump back by 7-9 s.
    let mut plan: Vec<Option<usize>> = (0..GAP).map(Some).collect();
    plan.extend(std::iter::repeat_n(None, BACK - GAP));
    plan.extend(RETURN.map(Some));
    let cut = dir.path().join("cut");
    let stamps = recut(&seq, &cut, &plan);
    // Both schedules at once: the deterministic run uses one core.
    std::thread::scope(|scope| {
        for deterministic in [true, false] {
            let (seq, cut, plan, stamps) = (&seq, &cut, &plan, &stamps);
            let out = dir.path().join(format!("run_{deterministic}"));
            scope.spawn(move || {
                check_relocalisation(seq, cut, &out, plan, stamps, deterministic);
            });
        }
    });

    // A settings file naming a missing vocabulary stops the run with the key and the file.
    let settings = dir.path().join("settings.yaml");
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("config/settings.yaml"))
            .unwrap()
            .replace("../third_party/rdhvoc_k10_l4.txt", "no_such_voc.txt");
    std::fs::write(&settings, text).unwrap();
    let failed = Command::new(BIN)
        .args([
            "run",
            cut.to_str().unwrap(),
            dir.path().join("x").to_str().unwrap(),
        ])
        .args([
            "--settings",
            settings.to_str().unwrap(),
            "--max-frames",
            "1",
            "-q",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&failed.stderr);
    assert!(!failed.status.success());
    assert!(
        stderr.contains("Vocabulary.file") && stderr.contains("no_such_voc.txt"),
        "{stderr}"
    );
}
