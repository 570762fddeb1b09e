//! A new map after a lost stretch, merged when loop closing recognises the old one: the
//! synthetic `loop` walk (600 frames at 0.75 scale, the loop test's render) is re-cut to jump
//! from frame 100 to frame 200, into a stretch of the room the map has never seen. Relocalisation
//! cannot succeed there, so with `Tracking.relocalisationFrames: 10` the tracker starts a new
//! map on the 11th frame after the jump and tracks on; when the walk comes back to its start, loop
//! closing merges the two maps (the new map's first pose, chained across the jump by the motion
//! model, is metres off). With `Tracking.relocalisationFrames: 0` the same frames stay lost until
//! relocalisation finds the old map again.
//!
//! Without the thermal mask, so that the test is about the maps and not about the mask's
//! geometric check (a new map's points outside the thermal view start unverified).
//!
//! A young map that relocalises in the older one joins it at once: `walking_xyz` with a person
//! filling the view for 30 frames (second test, with the mask).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::recut::recut;
use common::{ate, rendered, rendered_for_one_test, run_json, run_with_settings_and};
use rdhslam::pipeline::settings::RunSettings;

const FRAMES: usize = 600;
/// The jump: frames 0..JUMP_FROM, then JUMP_TO..FRAMES.
const JUMP_FROM: usize = 100;
const JUMP_TO: usize = 200;
const RELOCALISATION_FRAMES: usize = 10;

fn run(seq: &std::path::Path, out: &std::path::Path, relocalisation_frames: i32) {
    let settings = RunSettings {
        relocalisation_frames,
        ..RunSettings::default()
    };
    run_with_settings_and(seq, out, &settings, &["--no-thermal-mask"]);
}

#[test]
#[ignore = "renders 600 frames of the loop preset (270 CPU-s, shared with the loop test) and runs 500 of them twice: ~3 min"]
fn a_jump_into_unmapped_space_starts_a_new_map_that_loop_closing_merges() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("loop", FRAMES, &["--scale", "0.75"]);
    let cut = dir.path().join("cut");
    let plan: Vec<Option<usize>> = (0..JUMP_FROM).chain(JUMP_TO..FRAMES).map(Some).collect();
    recut(&seq, &cut, &plan);
    let (with, without) = (dir.path().join("new_maps"), dir.path().join("lost"));
    run(&cut, &with, RELOCALISATION_FRAMES as i32);
    run(&cut, &without, 0);

    let j = run_json(&with);
    let maps = &j["maps"];
    println!("maps: {maps}; lost frames {}", j["states"]["lost"]);
    for l in j["loop_closing"]["loops"].as_array().unwrap() {
        println!(
            "loop at frame {} with frame {}: corrected by {:.2} m / {:.1} deg, merged maps: {}",
            l["frame_index"],
            l["loop_frame_index"],
            l["correction_m"].as_f64().unwrap(),
            l["correction_deg"].as_f64().unwrap(),
            l["merged_maps"]
        );
    }
    let new_maps: Vec<u64> = maps["new_map_frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(
        new_maps,
        [(JUMP_FROM + 1 + RELOCALISATION_FRAMES) as u64],
        "one new map, started on the first frame after the relocalisation tries"
    );
    // The jump's frame (lost by tracking) and the frames that tried relocalisation.
    let lost = 1 + RELOCALISATION_FRAMES;
    assert_eq!(j["states"]["lost"].as_u64().unwrap() as usize, lost);
    assert_eq!(maps["merges"], 1, "loop closing merged the maps");
    // The loop's correction (metres, tens of degrees) shows the chain across the jump was wrong:
    // the gap takes the correction, the maps keep their shape.
    assert!(
        j["loop_closing"]["loops"]
            .as_array()
            .unwrap()
            .iter()
            .all(|l| l["gap_trusted"] == false),
        "a chain across a jump was trusted"
    );
    assert_eq!(maps["maps_at_end"], 1);

    let (a, n) = ate(&cut, &with);
    let (b, nb) = ate(&cut, &without);
    println!(
        "ATE {:.2} cm over {n} poses with new maps, {:.2} cm over {nb} poses relocalising only",
        a * 100.0,
        b * 100.0
    );
    assert_eq!(n, plan.len() - lost);
    // Measured 5.3 cm after a merge that moved the new map by 4.2 m; the same walk without
    // the jump ends at 3.3-3.5 cm (the loop test).
    assert!(a < 0.07, "ATE {:.2} cm after the merge", a * 100.0);
    assert!(
        nb + 200 < n,
        "relocalising only tracked {nb} frames, the new map {n}: the new map must track the \
         unmapped stretch"
    );
}

/// A person walks into the view of `walking_xyz` (seed 3, 150 frames) and fills it from frame 61
/// to 90: relocalising only, the tracker waits until frame 112, when the view lets it relocalise
/// in the map again (99 poses). With a new map on the first frame that could start one, the
/// young map tracks from frame 91 and keeps trying to relocalise in the older map; when it does
/// (frame 112, the young map a few keyframes old), it moves into the older map's world and the
/// two are one: more frames tracked, at the older map's accuracy (measured 1.45 cm over 120
/// poses against 1.39 cm over 99).
#[test]
fn a_young_map_that_relocalises_in_the_older_one_moves_into_it() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered_for_one_test(dir.path(), "walking_xyz", 150, &["--seed", "3"]);
    let (rejoined, waited) = (dir.path().join("rejoined"), dir.path().join("waited"));
    std::thread::scope(|s| {
        s.spawn(|| run_masked(&seq, &rejoined, 1));
        s.spawn(|| run_masked(&seq, &waited, 0));
    });
    let j = run_json(&rejoined);
    let maps = &j["maps"];
    println!("maps: {maps}");
    let new_maps = maps["new_map_frames"].as_array().unwrap();
    let rejoins = maps["rejoin_frames"].as_array().unwrap();
    assert_eq!(new_maps.len(), 1, "one new map");
    assert_eq!(rejoins.len(), 1, "the young map rejoined the older one");
    assert!(rejoins[0].as_u64() > new_maps[0].as_u64());
    assert_eq!(maps["maps_at_end"], 1);
    let frames = j["per_frame"].as_array().unwrap();
    let at = rejoins[0].as_u64().unwrap() as usize;
    assert_eq!(frames[at]["slam"]["method"], "RejoinedMap");
    assert!(frames[at]["slam"]["relocalised_keyframe"].as_i64().unwrap() >= 0);

    let (a, n) = ate(&seq, &rejoined);
    let (b, nb) = ate(&seq, &waited);
    println!(
        "ATE {:.2} cm over {n} poses with the young map rejoined, {:.2} cm over {nb} poses \
         relocalising only",
        a * 100.0,
        b * 100.0
    );
    assert!(
        n >= nb + 15,
        "{n} poses against {nb}: the young map must track the gap's end"
    );
    assert!(
        a <= 1.1 * b,
        "ATE {:.2} cm over {n} poses against {:.2} cm over {nb}: the rejoined map must sit in \
         the older one's world",
        a * 100.0,
        b * 100.0
    );
}

fn run_masked(seq: &std::path::Path, out: &std::path::Path, relocalisation_frames: i32) {
    let settings = RunSettings {
        relocalisation_frames,
        ..RunSettings::default()
    };
    run_with_settings_and(seq, out, &settings, &[]);
}
