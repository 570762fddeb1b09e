//! Loop closing end to end: the synthetic `loop` preset walks a 21.5 m loop around a
//! room and on past its start into a second lap; `rdhslam run` must detect the revisit, close
//! the loop (run.json says when) and end within 4.5 cm ATE over the 21.5 m walk, at least 1.5x
//! lower than the same run with `--no-loop-closing`. (How much lower depends on how far the
//! odometry drifts without the loop: 28 cm when every frame's keyframe decision saw local
//! mapping idle, 7 cm with the deterministic schedule's mapping delay; with loop closing 3.5 and
//! 3.3 cm.)
//!
//! The walk is rendered at 0.75 scale (depth 384x318): at full scale the render costs ~770
//! CPU-s, at 0.5 scale tracking is lost in the first corner (frames 120-470).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{ate, rdhslam_concurrently, rendered, rendered_for_one_test, run_json};
use rdhslam::pipeline::settings::RunSettings;
use std::path::Path;

/// Frames of the rendered walk (30 fps).
const FRAMES: usize = 600;
/// Image scale of the render.
const SCALE: &str = "0.75";

#[test]
#[ignore = "renders 600 frames of the loop preset (270 CPU-s) and runs them twice: ~5 min"]
fn loop_preset_loop_is_closed_within_4_5_cm_and_1_5x_lower_than_without_loop_closing() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("loop", FRAMES, &["--scale", SCALE]);
    let s = seq.to_str().unwrap();
    let (with, without) = (dir.path().join("with"), dir.path().join("without"));
    let common = ["--deterministic", "--no-map", "-q"];
    rdhslam_concurrently(&[
        &[&["run", s, with.to_str().unwrap()][..], &common].concat(),
        &[
            &["run", s, without.to_str().unwrap(), "--no-loop-closing"][..],
            &common,
        ]
        .concat(),
    ]);
    let j = run_json(&with);
    let lc = &j["loop_closing"];
    println!("loop closing counters: {}", lc["counters"]);
    let loops = lc["loops"].as_array().unwrap();
    for l in loops {
        println!(
            "loop closed at frame {} (keyframe {}) with the keyframe of frame {} (keyframe {}): \
             {} BoW matches, {} RANSAC inliers, {} inliers, corrected by {:.3} m / {:.2} deg, \
             {} points fused, global BA done: {}",
            l["frame_index"],
            l["keyframe"],
            l["loop_frame_index"],
            l["loop_keyframe"],
            l["bow_matches"],
            l["ransac_inliers"],
            l["inliers"],
            l["correction_m"].as_f64().unwrap(),
            l["correction_deg"].as_f64().unwrap(),
            l["points_fused"],
            l["global_ba_done"],
        );
    }
    let (a, na) = ate(&seq, &with);
    let (b, nb) = ate(&seq, &without);
    println!(
        "loop preset ({FRAMES} frames, scale {SCALE}): ATE RMSE {:.2} cm with loop closing ({na} poses), \
         {:.2} cm without ({nb} poses), ratio {:.2}",
        a * 100.0,
        b * 100.0,
        b / a
    );
    assert_eq!(j["states"]["lost"], 0, "frames lost with loop closing");
    assert_eq!(
        run_json(&without)["states"]["lost"],
        0,
        "frames lost without"
    );
    assert_eq!((na, nb), (FRAMES, FRAMES), "every frame tracked");
    assert!(!loops.is_empty(), "no loop closed: {}", lc["counters"]);
    assert_eq!(
        lc["counters"]["loops_closed"].as_u64().unwrap() as usize,
        loops.len()
    );
    // The loop is closed on the return: the detecting keyframe is late in the walk, the matched
    // one early.
    let l = &loops[0];
    let (at, to) = (
        l["frame_index"].as_u64().unwrap() as usize,
        l["loop_frame_index"].as_u64().unwrap() as usize,
    );
    assert!(
        at > FRAMES / 2 && to < FRAMES / 4,
        "loop from frame {at} to {to}"
    );
    assert!(a <= 0.045, "ATE {a} m with loop closing");
    assert!(a * 1.5 <= b, "ATE {a} m with loop closing, {b} m without");
}

/// Seed 3 of the same walk: at frames 128-144 a person fills much of the view, the mask removes
/// them and 26-60 verified points remain matched (beside 80-190 points outside the thermal view
/// that agree with the pose but are not verified yet). Those frames must stay tracked, so the
/// loop is closed as without the mask, at no more than the unmasked run's ATE + 10 %
/// (measured 1.9 cm masked, 3.9 cm unmasked).
#[test]
#[ignore = "renders 600 frames of the loop preset with another seed (270 CPU-s) and runs them twice: ~4 min"]
fn a_person_filling_the_view_loses_no_frame_and_the_loop_still_closes() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered_for_one_test(
        dir.path(),
        "loop",
        FRAMES,
        &["--scale", SCALE, "--seed", "3"],
    );
    let (masked, unmasked) = run_masked_and_unmasked(&seq, dir.path(), &[]);
    let j = run_json(&masked);
    let (a, na) = ate(&seq, &masked);
    let (b, nb) = ate(&seq, &unmasked);
    println!(
        "loop preset seed 3: ATE {:.2} cm masked ({na} poses), {:.2} cm unmasked ({nb} poses); \
         loops {}",
        a * 100.0,
        b * 100.0,
        j["loop_closing"]["counters"]
    );
    assert_eq!(j["states"]["lost"], 0, "frames lost with the mask");
    assert_eq!(na, FRAMES);
    assert!(
        !j["loop_closing"]["loops"].as_array().unwrap().is_empty(),
        "no loop closed with the mask"
    );
    assert!(
        a <= 1.1 * b,
        "ATE {:.2} cm masked against {:.2} cm unmasked",
        a * 100.0,
        b * 100.0
    );
}

/// Seed 202 of the same walk: at frames 130-147 a person fills up to half of the view and the
/// mask leaves 26-340 keypoints, too few to track (lost from frame 136). With
/// `Tracking.relocalisationFrames: 1` the tracker does not wait for relocalisation while the rest
/// of the walk goes by: the first frame that could start a map and fails to relocalise starts one
/// (chained to the last pose across the gap), and when the walk returns to its start loop closing
/// joins the two maps. The correction the loop finds is
/// small against the path, so the chained gap is trusted and bends with the rest of the graph,
/// and the ATE over every tracked frame stays within the loop test's bound (measured 3.39 cm
/// over 587 frames, the unmasked run 2.42 cm over 600: 1.4x). Moving the new map rigidly onto
/// the old one instead (the gap not trusted) leaves the loop's drift in the gap: 11.2 cm.
/// Waiting for relocalisation tracked 279 frames.
#[test]
#[ignore = "renders 600 frames of the loop preset with another seed (270 CPU-s) and runs them twice: ~4 min"]
fn a_person_filling_the_view_costs_only_those_frames_and_the_new_map_is_merged() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered_for_one_test(
        dir.path(),
        "loop",
        FRAMES,
        &["--scale", SCALE, "--seed", "202"],
    );
    let settings = RunSettings {
        relocalisation_frames: 1,
        ..RunSettings::default()
    };
    let settings_file = dir.path().join("settings.yaml");
    std::fs::write(&settings_file, settings.to_yaml()).unwrap();
    let (masked, unmasked) = run_masked_and_unmasked(
        &seq,
        dir.path(),
        &["--settings", settings_file.to_str().unwrap()],
    );
    let j = run_json(&masked);
    let (a, na) = ate(&seq, &masked);
    let (b, nb) = ate(&seq, &unmasked);
    println!(
        "loop preset seed 202: ATE {:.2} cm masked ({na} poses), {:.2} cm unmasked ({nb} poses); \
         maps {}; loops {}",
        a * 100.0,
        b * 100.0,
        j["maps"],
        j["loop_closing"]["loops"]
    );
    let frames = j["per_frame"].as_array().unwrap();
    let min_init = u64::try_from(settings.min_init_points).unwrap();
    // A lost frame is one that shows too little to start a map, or the one relocalisation try
    // before a new map (Tracking.relocalisationFrames: 1).
    let lost: Vec<usize> = (0..frames.len())
        .filter(|&i| frames[i]["slam"]["state"] != "Ok")
        .collect();
    let lost_with_view: Vec<usize> = lost
        .iter()
        .copied()
        .filter(|&i| frames[i]["slam"]["n_with_depth"].as_u64().unwrap() >= min_init)
        .collect();
    let new_maps = j["maps"]["new_map_frames"].as_array().unwrap();
    assert!(
        lost_with_view.len() <= new_maps.len(),
        "frames lost though they could start a map: {lost_with_view:?} (new maps {new_maps:?})"
    );
    assert!(
        lost.iter().all(|&i| i < 160),
        "lost frames {lost:?}: from frame 160 on nobody fills the view"
    );
    assert_eq!(new_maps.len(), 1, "one new map after the person");
    assert_eq!(j["maps"]["maps_at_end"], 1, "the new map was merged");
    let loops = j["loop_closing"]["loops"].as_array().unwrap();
    assert!(
        loops
            .iter()
            .any(|l| l["merged_maps"] == true && l["gap_trusted"] == true),
        "no loop joined the maps trusting the chained gap"
    );
    assert_eq!(na, FRAMES - lost.len());
    assert!(
        a <= 0.045 && a <= 1.6 * b,
        "ATE {:.2} cm masked ({na} poses) against {:.2} cm unmasked ({nb} poses)",
        a * 100.0,
        b * 100.0
    );
}

/// Deterministic runs of `seq` with the thermal mask and without, at once, into `dir`/masked and
/// `dir`/unmasked.
fn run_masked_and_unmasked(
    seq: &Path,
    dir: &Path,
    extra: &[&str],
) -> (std::path::PathBuf, std::path::PathBuf) {
    let s = seq.to_str().unwrap();
    let (masked, unmasked) = (dir.join("masked"), dir.join("unmasked"));
    let common = [&["--deterministic", "--no-map", "-q"][..], extra].concat();
    rdhslam_concurrently(&[
        &[&["run", s, masked.to_str().unwrap()][..], &common].concat(),
        &[
            &["run", s, unmasked.to_str().unwrap(), "--no-thermal-mask"][..],
            &common,
        ]
        .concat(),
    ]);
    (masked, unmasked)
}
