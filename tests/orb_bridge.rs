//! ORB extractor and matcher through the cxx bridge: budget and spread, rotation by 90 degrees,
//! the static mask, determinism, error paths; on real 7-Scenes frames, spread and the share of
//! matches that agree with the ground-truth motion.
//!
//! Synthetic images are random rectangles plus noise from a fixed-seed SplitMix64 generator, so
//! every count asserted here is reproducible.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::{to_gray, Rng};
use nalgebra::{Point3, Vector3};
use rdhslam::core::real_data::require_shared_data_dir;
use rdhslam::core::sequence::{read_depth_png, read_rgb};
use rdhslam::core::tum::read_tum;
use rdhslam::core::{Sequence, SequenceOptions};
use rdhslam::slam::{
    extract_orb, hamming, match_descriptors, MatchOptions, OrbFeatures, OrbSettings, SlamError,
};
use std::time::Instant;

const W: usize = 640;
const H: usize = 480;

/// A `w` x `h` grey image of random overlapping rectangles (4..80 px) with +-4 grey noise.
fn rectangles(w: usize, h: usize, seed: u64) -> Vec<u8> {
    let mut rng = Rng(seed);
    let mut img = vec![128u8; w * h];
    for _ in 0..900 {
        let rw = 4 + rng.below(76);
        let rh = 4 + rng.below(76);
        let x0 = rng.below(w);
        let y0 = rng.below(h);
        let v = rng.below(256) as u8;
        for y in y0..(y0 + rh).min(h) {
            for x in x0..(x0 + rw).min(w) {
                img[y * w + x] = v;
            }
        }
    }
    for p in &mut img {
        let n = rng.below(9) as i32 - 4;
        *p = (*p as i32 + n).clamp(0, 255) as u8;
    }
    img
}

/// Rotate a row-major image by 90 degrees clockwise: pixel (x, y) goes to (h - 1 - y, x).
fn rotate_cw(img: &[u8], w: usize, h: usize) -> Vec<u8> {
    let mut out = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            out[x * h + (h - 1 - y)] = img[y * w + x];
        }
    }
    out
}

/// Share of keypoints in each image quadrant (top-left, top-right, bottom-left, bottom-right).
fn quadrant_shares(f: &OrbFeatures, w: usize, h: usize) -> [f64; 4] {
    let mut counts = [0usize; 4];
    for k in &f.keypoints {
        let q = usize::from(k.x >= w as f32 / 2.0) + 2 * usize::from(k.y >= h as f32 / 2.0);
        counts[q] += 1;
    }
    counts.map(|c| c as f64 / f.len().max(1) as f64)
}

fn check_budget_and_spread(f: &OrbFeatures, w: usize, h: usize, min_share: f64, what: &str) {
    let n = f.len();
    assert!((900..=1000).contains(&n), "{what}: {n} keypoints");
    assert_eq!(f.descriptors.len(), 32 * n);
    let shares = quadrant_shares(f, w, h);
    for s in shares {
        assert!(s >= min_share, "{what}: quadrant shares {shares:?}");
    }
    let mut levels = [0usize; 8];
    for k in &f.keypoints {
        levels[k.level as usize] += 1;
    }
    assert!(
        levels.iter().all(|&c| c > 0),
        "{what}: levels used {levels:?}"
    );
    println!("{what}: {n} keypoints, quadrants {shares:.3?}, per level {levels:?}");
}

fn error_of<T: std::fmt::Debug>(r: Result<T, SlamError>) -> String {
    match r {
        Ok(v) => panic!("expected an error, got {v:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn synthetic_image_fills_the_budget_over_the_whole_image() {
    let img = rectangles(W, H, 1);
    let f = extract_orb(&img, W, H, None, &OrbSettings::default()).unwrap();
    check_budget_and_spread(&f, W, H, 0.15, "synthetic");
    for k in &f.keypoints {
        assert!((0.0..std::f32::consts::TAU).contains(&k.angle), "{k:?}");
        assert!(k.x >= 0.0 && k.x < W as f32 && k.y >= 0.0 && k.y < H as f32);
    }
}

#[test]
fn extraction_is_deterministic() {
    let img = rectangles(W, H, 2);
    let a = extract_orb(&img, W, H, None, &OrbSettings::default()).unwrap();
    let b = extract_orb(&img, W, H, None, &OrbSettings::default()).unwrap();
    assert_eq!(a, b);
}

#[test]
fn rotating_the_image_by_90_degrees_keeps_descriptors() {
    let settings = OrbSettings::default();
    let img = rectangles(W, H, 3);
    let rot = rotate_cw(&img, W, H);
    let a = extract_orb(&img, W, H, None, &settings).unwrap();
    let b = extract_orb(&rot, H, W, None, &settings).unwrap();
    let mut distances = Vec::new();
    let mut angle_errors = Vec::new();
    for (i, ka) in a.keypoints.iter().enumerate() {
        let s = settings.scale_factor.powi(ka.level) as f32;
        // The same level pixel in the rotated pyramid (its level height is the rotated width).
        let level_h = (H as f64 / settings.scale_factor.powi(ka.level)).round() as f32;
        let (xl, yl) = (ka.x / s, ka.y / s);
        let want = ((level_h - 1.0 - yl) * s, xl * s);
        let found = b.keypoints.iter().position(|kb| {
            kb.level == ka.level
                && (kb.x - want.0).abs() < 0.25 * s
                && (kb.y - want.1).abs() < 0.25 * s
        });
        if let Some(j) = found {
            let d = hamming(a.descriptor(i).unwrap(), b.descriptor(j).unwrap());
            distances.push(d);
            let mut da = b.keypoints[j].angle - ka.angle - std::f32::consts::FRAC_PI_2;
            da = (da + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU)
                - std::f32::consts::PI;
            angle_errors.push(da.abs());
        }
    }
    assert!(
        distances.len() >= a.len() / 3,
        "only {} of {} keypoints found again after rotation",
        distances.len(),
        a.len()
    );
    distances.sort_unstable();
    let median = distances[distances.len() / 2];
    angle_errors.sort_by(f32::total_cmp);
    let median_angle = angle_errors[angle_errors.len() / 2];
    let p95_angle = angle_errors[angle_errors.len() * 95 / 100];
    println!(
        "rotation: {} pairs, Hamming median {median}, 90th pct {}, angle error median {median_angle:.1e} / 95th pct {p95_angle:.1e} rad",
        distances.len(),
        distances[distances.len() * 9 / 10]
    );
    assert!(median < 40, "median Hamming distance {median}");
    // Exact at level 0; above it, bilinear resampling rounds some level pixels differently.
    assert!(
        median_angle < 1e-2,
        "orientation error median {median_angle} rad"
    );
    assert!(
        p95_angle < 0.05,
        "orientation error 95th percentile {p95_angle} rad"
    );
}

/// Euclidean distance from a point to an axis-aligned pixel rectangle [x0, x1) x [y0, y1).
fn distance_to_rect(x: f32, y: f32, r: (f32, f32, f32, f32)) -> f32 {
    let dx = (r.0 - x).max(0.0).max(x - (r.1 - 1.0));
    let dy = (r.2 - y).max(0.0).max(y - (r.3 - 1.0));
    (dx * dx + dy * dy).sqrt()
}

#[test]
fn masked_region_gets_no_keypoint_patch_and_budget_moves_elsewhere() {
    let settings = OrbSettings::default();
    let img = rectangles(W, H, 4);
    // A "person": a 160 x 300 block in the middle, plus a few isolated masked pixels.
    let rects = [
        (240usize, 400usize, 90usize, 390usize),
        (100, 101, 100, 101),
        (550, 551, 60, 61),
    ];
    let mut mask = vec![0u8; W * H];
    for &(x0, x1, y0, y1) in &rects {
        for y in y0..y1 {
            for x in x0..x1 {
                mask[y * W + x] = 255;
            }
        }
    }
    let unmasked = extract_orb(&img, W, H, None, &settings).unwrap();
    let masked = extract_orb(&img, W, H, Some(&mask), &settings).unwrap();
    let mut near = 0;
    for k in &masked.keypoints {
        let s = settings.scale_factor.powi(k.level) as f32;
        for &(x0, x1, y0, y1) in &rects {
            let d = distance_to_rect(k.x, k.y, (x0 as f32, x1 as f32, y0 as f32, y1 as f32));
            // Orientation disc and rotated test pairs reach 16 level pixels from the keypoint.
            assert!(
                d > 16.0 * s,
                "keypoint {k:?} is {d} px from masked block {x0}..{x1} x {y0}..{y1}"
            );
            if d < 30.0 * s {
                near += 1;
            }
        }
    }
    let inside_before = unmasked
        .keypoints
        .iter()
        .filter(|k| distance_to_rect(k.x, k.y, (240.0, 400.0, 90.0, 390.0)) < 1.0)
        .count();
    println!(
        "mask: {} keypoints unmasked ({} inside the block), {} masked, {} within 30 level px of a masked pixel",
        unmasked.len(),
        inside_before,
        masked.len(),
        near
    );
    assert!(
        inside_before > 50,
        "the block should hold keypoints without the mask"
    );
    assert!(
        masked.len() >= 900,
        "budget not redistributed: {}",
        masked.len()
    );
    assert!(near > 0, "the mask margin looks far too wide");

    // Everything masked: nothing to extract, no error.
    let all = vec![255u8; W * H];
    assert!(extract_orb(&img, W, H, Some(&all), &settings)
        .unwrap()
        .is_empty());
}

#[test]
fn wrong_sizes_and_bad_settings_are_errors() {
    let img = rectangles(64, 48, 5);
    let s = OrbSettings::default();
    let e = error_of(extract_orb(&img, 64, 47, None, &s));
    assert!(e.contains("grey image buffer holds 3072 bytes"), "{e}");
    let e = error_of(extract_orb(&img, 64, 48, Some(&[0u8; 10]), &s));
    assert!(e.contains("mask buffer holds 10 bytes"), "{e}");
    let e = error_of(extract_orb(&[], 0, 0, None, &s));
    assert!(e.contains("bad image size 0x0"), "{e}");
    let bad = OrbSettings {
        scale_factor: 1.0,
        ..s
    };
    let e = error_of(extract_orb(&img, 64, 48, None, &bad));
    assert!(e.contains("scale_factor"), "{e}");
    let bad = OrbSettings {
        min_fast_threshold: 30,
        ..s
    };
    let e = error_of(extract_orb(&img, 64, 48, None, &bad));
    assert!(e.contains("min_fast_threshold"), "{e}");
    // A tiny image is not an error: there is just no room for a patch.
    assert!(extract_orb(&img, 64, 48, None, &s).is_ok());
    let e = error_of(match_descriptors(
        &[0u8; 33],
        &[0u8; 32],
        &MatchOptions::default(),
    ));
    assert!(e.contains("query descriptor buffer length 33"), "{e}");
    let e = error_of(match_descriptors(
        &[0u8; 32],
        &[0u8; 31],
        &MatchOptions::default(),
    ));
    assert!(e.contains("train descriptor buffer length 31"), "{e}");
}

/// Shift an image by (dx, dy) pixels, filling the uncovered border with grey.
fn shifted(img: &[u8], w: usize, h: usize, dx: usize, dy: usize) -> Vec<u8> {
    let mut out = vec![128u8; w * h];
    for y in dy..h {
        for x in dx..w {
            out[y * w + x] = img[(y - dy) * w + (x - dx)];
        }
    }
    out
}

#[test]
fn matcher_finds_a_shift_and_its_filters_only_remove_matches() {
    let s = OrbSettings::default();
    let img = rectangles(W, H, 6);
    let moved = shifted(&img, W, H, 9, 5);
    let a = extract_orb(&img, W, H, None, &s).unwrap();
    let b = extract_orb(&moved, W, H, None, &s).unwrap();
    let plain = MatchOptions {
        ratio: 0.0,
        ..MatchOptions::default()
    };
    let all = match_descriptors(&a.descriptors, &b.descriptors, &plain).unwrap();
    let ratio =
        match_descriptors(&a.descriptors, &b.descriptors, &MatchOptions::default()).unwrap();
    let strict = MatchOptions {
        cross_check: true,
        min_distance_rejection: true,
        ..MatchOptions::default()
    };
    let paper = match_descriptors(&a.descriptors, &b.descriptors, &strict).unwrap();
    let correct = |ms: &[rdhslam::slam::DescriptorMatch]| {
        ms.iter()
            .filter(|m| {
                let (p, q) = (a.keypoints[m.query], b.keypoints[m.train]);
                // One level pixel of slack: the shift is not a whole number of level pixels.
                let tol = 1.5 * (s.scale_factor.powi(p.level) as f32);
                (q.x - p.x - 9.0).abs() < tol && (q.y - p.y - 5.0).abs() < tol
            })
            .count() as f64
            / ms.len().max(1) as f64
    };
    println!(
        "shift: {} / {} / {} matches (none / ratio / cross+2x-min), correct {:.3} / {:.3} / {:.3}",
        all.len(),
        ratio.len(),
        paper.len(),
        correct(&all),
        correct(&ratio),
        correct(&paper)
    );
    assert!(ratio.len() <= all.len() && paper.len() <= ratio.len());
    assert!(ratio.len() >= 400, "{} ratio-test matches", ratio.len());
    // Random rectangles repeat corners, so the ratio test alone leaves some ambiguity.
    assert!(correct(&ratio) >= 0.9 && correct(&paper) >= 0.95);
    let d_min = paper.iter().map(|m| m.distance).min().unwrap();
    assert!(paper.iter().all(|m| m.distance <= (2 * d_min).max(30)));
    for m in &ratio {
        assert_eq!(
            m.distance,
            hamming(
                a.descriptor(m.query).unwrap(),
                b.descriptor(m.train).unwrap()
            )
        );
    }
}

// ---- real data ------------------------------------------------------------------------------

#[test]
#[ignore = "needs real data in ../shared/data or $RDH_DATA_DIR"]
fn real_frames_fill_the_budget_and_spread() {
    let root = require_shared_data_dir().join("7scenes-50");
    let seq = Sequence::open(&root, &SequenceOptions::default()).unwrap();
    let s = OrbSettings::default();
    let mut times = Vec::new();
    for i in [0, 25, 49] {
        let frame = seq.load(i).unwrap();
        let gray = to_gray(&frame.rgb.data);
        let (w, h) = (frame.rgb.width, frame.rgb.height);
        let t = Instant::now();
        let f = extract_orb(&gray, w, h, None, &s).unwrap();
        times.push(t.elapsed().as_secs_f64() * 1e3);
        // The bottom-left quadrant of these frames is a blurred, plain red cupboard door.
        check_budget_and_spread(&f, w, h, 0.10, &format!("7-Scenes frame {i}"));
    }
    println!("extraction times (ms, C++ at -O2): {times:.1?}");
}

#[test]
#[ignore = "needs real data in ../shared/data or $RDH_DATA_DIR"]
fn consecutive_real_frames_match_consistently_with_the_true_motion() {
    let root = require_shared_data_dir().join("7scenes-50");
    let seq = Sequence::open(&root, &SequenceOptions::default()).unwrap();
    let gt = read_tum(&root.join("groundtruth.txt")).unwrap();
    let (fx, fy, cx, cy) = (585.0, 585.0, 320.0, 240.0);
    let s = OrbSettings::default();
    for (i, j) in [(0usize, 1usize), (20, 21), (40, 41)] {
        let files = (&seq.frames[i], &seq.frames[j]);
        let img_i = read_rgb(&files.0.rgb).unwrap();
        let img_j = read_rgb(&files.1.rgb).unwrap();
        let depth_i = read_depth_png(&files.0.depth).unwrap();
        let (w, h) = (img_i.width, img_i.height);
        let fi = extract_orb(&to_gray(&img_i.data), w, h, None, &s).unwrap();
        let fj = extract_orb(&to_gray(&img_j.data), w, h, None, &s).unwrap();
        let opts = MatchOptions::default();
        let matches = match_descriptors(&fi.descriptors, &fj.descriptors, &opts).unwrap();
        let pose_of = |t: f64| {
            gt.poses
                .iter()
                .find(|p| (p.timestamp - t).abs() < 1e-3)
                .unwrap()
                .world_from_cam
        };
        let world_from_i = pose_of(files.0.timestamp);
        let world_from_j = pose_of(files.1.timestamp);
        let j_from_i = world_from_j.inverse() * world_from_i;
        let (mut with_depth, mut consistent) = (0usize, 0usize);
        for m in &matches {
            let k = fi.keypoints[m.query];
            let (u, v) = (k.x.round() as usize, k.y.round() as usize);
            let z = depth_i.data[v.min(h - 1) * w + u.min(w - 1)];
            if z == 0 {
                continue;
            }
            let z = z as f64 / 1000.0;
            let p_i = Point3::new((k.x as f64 - cx) * z / fx, (k.y as f64 - cy) * z / fy, z);
            let p_j = j_from_i * p_i;
            let proj = Vector3::new(fx * p_j.x / p_j.z + cx, fy * p_j.y / p_j.z + cy, 0.0);
            let kj = fj.keypoints[m.train];
            with_depth += 1;
            if ((proj.x - kj.x as f64).powi(2) + (proj.y - kj.y as f64).powi(2)).sqrt() < 3.0 {
                consistent += 1;
            }
        }
        let share = consistent as f64 / with_depth.max(1) as f64;
        println!(
            "frames {i}->{j}: {} matches, {with_depth} with depth, {:.1}% consistent with the true motion",
            matches.len(),
            100.0 * share
        );
        assert!(matches.len() >= 200, "{} matches", matches.len());
        assert!(with_depth >= 150, "{with_depth} matches with depth");
        assert!(share >= 0.8, "only {:.1}% consistent", 100.0 * share);
    }
}
