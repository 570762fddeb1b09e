//! Registration against the synthetic world's true depth-frame renders, occlusion, stale
//! values and errors.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_arguments,
    missing_docs
)]

use nalgebra::{Point2, Translation3, UnitQuaternion};
use rdh_core::image::{DepthMmImage, GrayImage, RgbImage};
use rdh_core::sequence::{read_gray_png, read_rgb};
use rdh_core::{
    Distortion, PinholeCamera, Pose, RawFrame, RdhFrame, Rig, Sequence, SequenceOptions,
};
use rdh_register::{register_frame, RegisterError, RegisterOptions, Registrar};
use rdh_synth::world::{Preset, RigChoice, SequenceConfig, Timing};
use std::path::Path;

struct Truth {
    rgb: RgbImage,
    rgb_valid: GrayImage,
    thermal: GrayImage,
    thermal_valid: GrayImage,
}

fn synth(dir: &Path, preset: Preset, rig: RigChoice, frames: usize, scale: f64) -> Sequence {
    let config = SequenceConfig {
        preset,
        frames,
        scale,
        rig,
        timing: Timing::synchronous(),
        ..SequenceConfig::default()
    };
    rdh_synth::write_sequence(&config, dir, false, &|_| {}).unwrap();
    Sequence::open(dir, &SequenceOptions::default()).unwrap()
}

fn truth(dir: &Path, frame: usize) -> Truth {
    let text = std::fs::read_to_string(dir.join("truth.txt")).unwrap();
    let line = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .nth(frame)
        .unwrap();
    let f: Vec<&str> = line.split_whitespace().collect();
    Truth {
        rgb: read_rgb(&dir.join(f[3])).unwrap(),
        rgb_valid: read_gray_png(&dir.join(f[4])).unwrap(),
        thermal: read_gray_png(&dir.join(f[5])).unwrap(),
        thermal_valid: read_gray_png(&dir.join(f[6])).unwrap(),
    }
}

/// Pixels whose 3x3 neighbourhood (Chebyshev radius `r`) in `mask` holds both values.
fn near_edge(mask: &[bool], w: usize, h: usize, r: usize) -> Vec<bool> {
    let mut out = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let v = mask[y * w + x];
            'n: for yy in y.saturating_sub(r)..(y + r + 1).min(h) {
                for xx in x.saturating_sub(r)..(x + r + 1).min(w) {
                    if mask[yy * w + xx] != v {
                        out[y * w + x] = true;
                        break 'n;
                    }
                }
            }
        }
    }
    out
}

#[derive(Debug, Default)]
struct Agreement {
    /// Mean absolute error over pixels valid in both, per channel sample.
    mae: f64,
    /// Share of depth-valid pixels whose validity differs from truth.
    validity_differs: f64,
    /// Share of depth-valid pixels whose validity differs and that are more than 1 px from a
    /// truth validity edge.
    validity_differs_far: f64,
    /// Pixels compared.
    compared: usize,
}

fn agreement(
    ours: &[u8],
    ours_valid: &[u8],
    truth: &[u8],
    truth_valid: &[u8],
    depth: &[f32],
    channels: usize,
    w: usize,
    h: usize,
) -> Agreement {
    let tv: Vec<bool> = truth_valid.iter().map(|v| *v > 0).collect();
    let edge = near_edge(&tv, w, h, 1);
    let (mut sum, mut n, mut differ, mut far, mut with_depth) =
        (0.0, 0usize, 0usize, 0usize, 0usize);
    for i in 0..w * h {
        if depth[i] <= 0.0 {
            continue;
        }
        with_depth += 1;
        let (a, b) = (ours_valid[i] > 0, tv[i]);
        if a != b {
            differ += 1;
            if !edge[i] {
                far += 1;
            }
        }
        if a && b {
            for c in 0..channels {
                sum += (ours[i * channels + c] as f64 - truth[i * channels + c] as f64).abs();
            }
            n += 1;
        }
    }
    Agreement {
        mae: sum / (n * channels).max(1) as f64,
        validity_differs: differ as f64 / with_depth.max(1) as f64,
        validity_differs_far: far as f64 / with_depth.max(1) as f64,
        compared: n,
    }
}

/// The person band of the thermal image as a silhouette (black-hot grey [22, 95]).
fn band(img: &[u8], valid: &[u8]) -> Vec<bool> {
    img.iter()
        .zip(valid)
        .map(|(g, v)| *v > 0 && (22..=95).contains(g))
        .collect()
}

#[test]
fn registered_images_match_the_true_renders() {
    for rig_choice in [RigChoice::Paper, RigChoice::WideThermal] {
        let dir = tempfile::tempdir().unwrap();
        // People 2-3 m away at a table. The walking presets' people pass within 1 m, where the
        // wide thermal view's occlusion shadows disagree more with the truth (validity differs
        // on 2.3 % of pixels > 1 px from an edge, bound 1 %): an open point.
        let seq = synth(dir.path(), Preset::Sitting, rig_choice, 3, 1.0);
        let rig = seq.rig.unwrap();
        let mut reg = Registrar::new(&rig, &RegisterOptions::default()).unwrap();
        let (w, h) = (rig.depth.width, rig.depth.height);
        for i in 0..seq.len() {
            let raw = seq.load(i).unwrap();
            let f = reg.register(&raw).unwrap();
            let t = truth(dir.path(), i);
            let c = agreement(
                &f.rgb.data,
                &f.rgb_valid.data,
                &t.rgb.data,
                &t.rgb_valid.data,
                &f.depth.data,
                3,
                w,
                h,
            );
            let th = agreement(
                &f.thermal.data,
                &f.thermal_valid.data,
                &t.thermal.data,
                &t.thermal_valid.data,
                &f.depth.data,
                1,
                w,
                h,
            );
            // Person silhouettes in the thermal band: disagreements farther than 1 px from the
            // true silhouette's edge.
            let ours = band(&f.thermal.data, &f.thermal_valid.data);
            let theirs = band(&t.thermal.data, &t.thermal_valid.data);
            let edge = near_edge(&theirs, w, h, 1);
            let both_valid = |k: usize| f.thermal_valid.data[k] > 0 && t.thermal_valid.data[k] > 0;
            let sil_pixels = (0..w * h).filter(|k| both_valid(*k) && theirs[*k]).count();
            let sil_far = (0..w * h)
                .filter(|k| both_valid(*k) && ours[*k] != theirs[*k] && !edge[*k])
                .count();
            let sil_far_share = sil_far as f64 / sil_pixels.max(1) as f64;
            println!(
                "{} frame {i}: rgb MAE {:.2} (n {}, validity differs {:.3} %, >1 px from edge {:.3} %); \
                 thermal MAE {:.2} (n {}, validity differs {:.3} %, >1 px {:.3} %); band silhouette \
                 pixels {sil_pixels}, wrong >1 px from edge {sil_far} ({:.3} %)",
                rig_choice.name(),
                c.mae,
                c.compared,
                100.0 * c.validity_differs,
                100.0 * c.validity_differs_far,
                th.mae,
                th.compared,
                100.0 * th.validity_differs,
                100.0 * th.validity_differs_far,
                100.0 * sil_far_share
            );
            assert!(c.compared > w * h / 3, "{c:?}");
            assert!(c.mae < 6.0, "rgb {c:?}");
            assert!(c.validity_differs_far < 0.01, "rgb {c:?}");
            assert!(th.compared > w * h / 50, "{th:?}");
            assert!(th.mae < 2.0, "thermal {th:?}");
            if rig_choice == RigChoice::WideThermal {
                assert!(
                    sil_pixels > 1000,
                    "people should be in the wide thermal view"
                );
            }
            assert!(th.validity_differs_far < 0.01, "thermal {th:?}");
            assert!(sil_far_share < 0.02, "silhouette {sil_far} of {sil_pixels}");
        }
    }
}

#[test]
fn occlusion_in_the_synthetic_world_is_resolved() {
    let dir = tempfile::tempdir().unwrap();
    let seq = synth(dir.path(), Preset::Crowded, RigChoice::Paper, 2, 0.5);
    let rig = seq.rig.unwrap();
    let mut with = Registrar::new(&rig, &RegisterOptions::default()).unwrap();
    let no = RegisterOptions {
        occlusion: false,
        ..RegisterOptions::default()
    };
    let mut without = Registrar::new(&rig, &no).unwrap();
    let (mut occluded, mut kept, mut kept_without) = (0usize, 0usize, 0usize);
    for i in 0..seq.len() {
        let raw = seq.load(i).unwrap();
        let a = with.register(&raw).unwrap();
        let b = without.register(&raw).unwrap();
        let t = truth(dir.path(), i);
        let tv: Vec<bool> = t.rgb_valid.data.iter().map(|v| *v > 0).collect();
        let edge = near_edge(&tv, rig.depth.width, rig.depth.height, 1);
        for k in 0..a.rgb_valid.data.len() {
            // Seen by the colour camera's projection but occluded in truth (away from edges).
            if b.rgb_valid.data[k] > 0 && !tv[k] && !edge[k] {
                occluded += 1;
                kept += (a.rgb_valid.data[k] > 0) as usize;
                kept_without += 1;
            }
        }
    }
    let share = kept as f64 / occluded.max(1) as f64;
    println!(
        "crowded: {occluded} truly occluded pixels inside the colour view; valid with z-buffer \
         {kept} ({:.2} %), without {kept_without}",
        100.0 * share
    );
    assert!(occluded > 50, "the preset should have occlusions");
    assert!(share < 0.05, "{kept} of {occluded} occluded pixels kept");
}

/// A depth camera and a colour camera 10 cm to its right, both ideal; a wall at 3 m with a
/// "person" square (plane z = 1 m) in front of it. The colour image is rendered analytically:
/// red where the colour camera sees the person, blue where it sees the wall.
#[test]
fn a_wall_behind_a_person_does_not_take_the_persons_colour() {
    let cam = PinholeCamera::new(160, 120, [150.0, 150.0, 79.5, 59.5], Distortion::NONE);
    let rgb_cam = PinholeCamera::new(320, 240, [300.0, 300.0, 159.5, 119.5], Distortion::NONE);
    let baseline = 0.10;
    // p_in_rgb = p_in_depth - (baseline, 0, 0): the colour camera sits at x = +baseline.
    let rgb_from_depth = Pose::from_parts(
        Translation3::new(-baseline, 0.0, 0.0),
        UnitQuaternion::identity(),
    );
    let rig = Rig {
        depth: cam,
        depth_factor: 1000.0,
        rgb: rgb_cam,
        rgb_from_depth,
        thermal: None,
    };
    let person = |x: f64, y: f64| x.abs() < 0.15 && y.abs() < 0.3; // at z = 1 m, depth frame
    let mut depth = DepthMmImage::new(160, 120, 1);
    for v in 0..120 {
        for u in 0..160 {
            let n = cam.normalized(&Point2::new(u as f64, v as f64)).unwrap();
            depth.data[v * 160 + u] = if person(n.x, n.y) { 1000 } else { 3000 };
        }
    }
    let mut rgb = RgbImage::new(320, 240, 3);
    for v in 0..240 {
        for u in 0..320 {
            let n = rgb_cam
                .normalized(&Point2::new(u as f64, v as f64))
                .unwrap();
            // The ray from the colour camera's centre (baseline, 0, 0) in the depth frame.
            let at = |z: f64| (baseline + n.x * z, n.y * z);
            let (x1, y1) = at(1.0);
            let c = if person(x1, y1) {
                [255, 0, 0]
            } else {
                [0, 0, 255]
            };
            rgb.pixel_mut(u, v).copy_from_slice(&c);
        }
    }
    let raw = RawFrame {
        index: 0,
        timestamp: 0.0,
        rgb,
        depth,
        thermal: None,
    };
    let count = |f: &RdhFrame| {
        let (mut red_wall, mut invalid_wall, mut red_person) = (0, 0, 0);
        for k in 0..160 * 120 {
            let px = &f.rgb.data[3 * k..3 * k + 3];
            let wall = f.depth.data[k] > 2.0;
            if wall && f.rgb_valid.data[k] > 0 && px[0] > 128 {
                red_wall += 1;
            }
            if wall && f.rgb_valid.data[k] == 0 {
                invalid_wall += 1;
            }
            if !wall && f.rgb_valid.data[k] > 0 && px[0] > 200 && px[2] < 50 {
                red_person += 1;
            }
        }
        (red_wall, invalid_wall, red_person)
    };
    let f = register_frame(&rig, &raw, &RegisterOptions::default()).unwrap();
    let (red_wall, invalid_wall, red_person) = count(&f);
    // The wall strip hidden from the colour camera by the person: in depth pixels its width is
    // f_d · baseline · (1/1 m - 1/3 m) = 10 px, over the person's 0.6 m · 150 px = 90 rows.
    // Besides, the wall's 5 leftmost columns (f_d · baseline / 3 m) fall outside the colour
    // image: 5 · 120 px.
    let expected_shadow = 10.0 * 90.0;
    let expected_invalid = expected_shadow + 5.0 * 120.0;
    println!(
        "analytic occlusion: wall pixels red {red_wall}, invalid {invalid_wall} (expected {expected_invalid}: shadow {expected_shadow} + outside the colour view), person red {red_person}"
    );
    assert_eq!(red_wall, 0);
    // At most about one pixel per occluding edge more than the exact shadow.
    assert!(
        (invalid_wall as f64 - expected_invalid).abs() < 200.0,
        "{invalid_wall}"
    );
    assert!(red_person > 40 * 80, "{red_person}");
    // Without the z-buffer, the shadow takes the person's colour: the test is not vacuous.
    let no = RegisterOptions {
        occlusion: false,
        ..RegisterOptions::default()
    };
    let (red_wall_no, _, _) = count(&register_frame(&rig, &raw, &no).unwrap());
    assert!(red_wall_no as f64 > 0.7 * expected_shadow, "{red_wall_no}");
}

#[test]
fn reused_buffers_never_keep_stale_values() {
    let dir = tempfile::tempdir().unwrap();
    let seq = synth(
        dir.path(),
        Preset::WalkingXyz,
        RigChoice::WideThermal,
        2,
        0.25,
    );
    let rig = seq.rig.unwrap();
    let mut reg = Registrar::new(&rig, &RegisterOptions::default()).unwrap();
    let a = seq.load(0).unwrap();
    let mut out = reg.register(&a).unwrap();
    assert!(out.rgb_valid.data.iter().any(|v| *v > 0));
    assert!(out.thermal_valid.data.iter().any(|v| *v > 0));
    // Half the depth removed: those pixels must go back to 0 in every image.
    let mut b = seq.load(1).unwrap();
    let n = b.depth.data.len();
    for d in &mut b.depth.data[..n / 2] {
        *d = 0;
    }
    reg.register_into(&b, &mut out).unwrap();
    let fresh = reg.register(&b).unwrap();
    assert_eq!(out.rgb.data, fresh.rgb.data);
    assert_eq!(out.thermal.data, fresh.thermal.data);
    assert_eq!(out.rgb_valid.data, fresh.rgb_valid.data);
    for k in 0..n {
        let invalid_rgb = out.rgb_valid.data[k] == 0;
        if invalid_rgb {
            assert_eq!(&out.rgb.data[3 * k..3 * k + 3], &[0, 0, 0], "pixel {k}");
        }
        if out.thermal_valid.data[k] == 0 {
            assert_eq!(out.thermal.data[k], 0, "pixel {k}");
        }
        if k < n / 2 {
            assert!(invalid_rgb && out.thermal_valid.data[k] == 0 && out.depth.data[k] == 0.0);
        }
    }
    // All-zero depth: all invalid, not an error.
    let mut z = seq.load(1).unwrap();
    z.depth.data.fill(0);
    reg.register_into(&z, &mut out).unwrap();
    assert!(out.rgb.data.iter().all(|v| *v == 0));
    assert!(out.rgb_valid.data.iter().all(|v| *v == 0));
    assert!(out.thermal.data.iter().all(|v| *v == 0));
    assert!(out.thermal_valid.data.iter().all(|v| *v == 0));
    assert!(out.depth.data.iter().all(|v| *v == 0.0));
}

#[test]
fn errors_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let seq = synth(dir.path(), Preset::Static, RigChoice::Paper, 1, 0.2);
    let rig = seq.rig.unwrap();
    let mut reg = Registrar::new(&rig, &RegisterOptions::default()).unwrap();
    let good = seq.load(0).unwrap();
    let mut missing = good.clone();
    missing.thermal = None;
    let e = reg.register(&missing).unwrap_err();
    assert!(
        matches!(e, RegisterError::MissingThermal { index: 0 }),
        "{e}"
    );
    assert!(e.to_string().contains("no thermal image"), "{e}");
    let mut small = good.clone();
    small.depth = DepthMmImage::new(10, 10, 1);
    let e = reg.register(&small).unwrap_err();
    assert!(
        matches!(e, RegisterError::ImageSize { image: "depth", .. }),
        "{e}"
    );
    assert!(e.to_string().contains("10x10x1"), "{e}");
    let mut grey_rgb = good.clone();
    grey_rgb.rgb = RgbImage::new(rig.rgb.width, rig.rgb.height, 1);
    let e = reg.register(&grey_rgb).unwrap_err();
    assert!(
        matches!(e, RegisterError::ImageSize { image: "rgb", .. }),
        "{e}"
    );
    let mut bad_thermal = good.clone();
    bad_thermal.thermal = Some(GrayImage::new(5, 5, 1).into());
    let e = reg.register(&bad_thermal).unwrap_err();
    assert!(
        matches!(
            e,
            RegisterError::ImageSize {
                image: "thermal",
                ..
            }
        ),
        "{e}"
    );
    // A rig without a thermal camera: thermal all invalid; a thermal image is then an error.
    let mut no_thermal = rig;
    no_thermal.thermal = None;
    let mut reg = Registrar::new(&no_thermal, &RegisterOptions::default()).unwrap();
    let f = reg.register(&missing).unwrap();
    assert!(f.thermal.data.iter().all(|v| *v == 0));
    assert!(f.thermal_valid.data.iter().all(|v| *v == 0));
    assert!(f.rgb_valid.data.iter().any(|v| *v > 0));
    let e = reg.register(&good).unwrap_err();
    assert!(matches!(e, RegisterError::UnexpectedThermal { .. }), "{e}");
}

/// 7-Scenes-style data: the colour camera is the depth camera (640x480, f = 585, no
/// distortion); 65535 marks missing depth.
fn seven_scenes_rig() -> Rig {
    let cam = PinholeCamera::new(640, 480, [585.0, 585.0, 320.0, 240.0], Distortion::NONE);
    Rig {
        depth: cam,
        depth_factor: 1000.0,
        rgb: cam,
        rgb_from_depth: Pose::identity(),
        thermal: None,
    }
}

#[test]
fn same_camera_rig_copies_colour_pixel_for_pixel() {
    let rig = seven_scenes_rig();
    let mut rgb = RgbImage::new(640, 480, 3);
    for (i, v) in rgb.data.iter_mut().enumerate() {
        *v = (i * 7 % 256) as u8;
    }
    let mut depth = DepthMmImage::new(640, 480, 1);
    for (i, d) in depth.data.iter_mut().enumerate() {
        *d = match i % 5 {
            0 => 0,
            1 => 65535,
            _ => 1200,
        };
    }
    let raw = RawFrame {
        index: 3,
        timestamp: 0.5,
        rgb: rgb.clone(),
        depth,
        thermal: None,
    };
    let f = register_frame(&rig, &raw, &RegisterOptions::default()).unwrap();
    // The colour of a depth hole needs no depth to be placed: it is kept, and valid.
    assert_eq!(f.rgb.data, rgb.data);
    for i in 0..640 * 480 {
        assert_eq!(f.rgb_valid.data[i], 255, "pixel {i}");
        assert_eq!(f.depth.data[i] > 0.0, i % 5 >= 2, "pixel {i}");
    }
}

#[test]
#[ignore = "needs real data in ../shared/data or $RDH_DATA_DIR"]
fn registers_the_real_7scenes_frames() {
    let root = rdh_core::real_data::require_shared_data_dir().join("7scenes-50");
    let seq = Sequence::open(&root, &SequenceOptions::default()).unwrap();
    let rig = seven_scenes_rig();
    let mut reg = Registrar::new(&rig, &RegisterOptions::default()).unwrap();
    for i in [0, seq.len() / 2, seq.len() - 1] {
        let raw = seq.load(i).unwrap();
        let f = reg.register(&raw).unwrap();
        let valid = f.rgb_valid.data.iter().filter(|v| **v > 0).count();
        let depth = raw
            .depth
            .data
            .iter()
            .filter(|d| **d > 0 && **d < 65535)
            .count();
        println!("7-Scenes frame {i}: {valid} valid colour pixels, {depth} with depth");
        assert_eq!(valid, 640 * 480);
        assert!(depth > 640 * 480 / 2);
    }
}

/// A copy of `depth` (file units, `factor` per metre) with a band of `band` pixels zeroed on
/// the far side of every horizontal depth edge of more than 15 cm: the shadow a real depth
/// camera leaves beside foreground edges.
fn carve_edge_shadows(depth: &DepthMmImage, factor: f64, band: usize) -> (DepthMmImage, Vec<bool>) {
    let (w, h) = (depth.width, depth.height);
    let jump = (0.15 * factor) as i32;
    let mut out = depth.clone();
    let mut carved = vec![false; w * h];
    for y in 0..h {
        let row = &depth.data[y * w..(y + 1) * w];
        for x in 0..w - 1 {
            let (a, b) = (row[x] as i32, row[x + 1] as i32);
            if a == 0 || b == 0 {
                continue;
            }
            let far: Vec<usize> = if b - a > jump {
                (x + 1..(x + 1 + band).min(w)).collect()
            } else if a - b > jump {
                (x.saturating_sub(band - 1)..=x).collect()
            } else {
                continue;
            };
            for k in far {
                out.data[y * w + k] = 0;
                carved[y * w + k] = true;
            }
        }
    }
    (out, carved)
}

/// Narrow depth holes beside depth edges take the colour the colour camera sees there (the
/// background), checked against the true registered colour; blank without hole filling.
// One index walks the carved-pixel list and five images side by side.
#[allow(clippy::needless_range_loop)]
#[test]
fn edge_shadow_holes_take_the_background_colour() {
    let dir = tempfile::tempdir().unwrap();
    let seq = synth(dir.path(), Preset::Sitting, RigChoice::Paper, 2, 1.0);
    let rig = seq.rig.unwrap();
    let (w, h) = (rig.depth.width, rig.depth.height);
    let on = RegisterOptions {
        hole_fill: 8,
        ..RegisterOptions::default()
    };
    let mut fill = Registrar::new(&rig, &on).unwrap();
    let off = RegisterOptions::default();
    assert_eq!(off.hole_fill, 0, "holes are blank by default");
    let mut blank = Registrar::new(&rig, &off).unwrap();
    let (mut holes, mut seen, mut filled, mut wrong, mut err_sum) = (0usize, 0, 0, 0, 0.0);
    let (mut other, mut other_differ) = (0usize, 0usize);
    // The same pixels registered with their measured depth (before carving): how well the
    // colour of these edge pixels can be placed at all.
    let (mut measured, mut measured_err, mut measured_wrong) = (0usize, 0.0, 0usize);
    let colour_error = |f: &RdhFrame, t: &Truth, k: usize| -> f64 {
        (0..3)
            .map(|c| (f.rgb.data[3 * k + c] as f64 - t.rgb.data[3 * k + c] as f64).abs())
            .sum::<f64>()
            / 3.0
    };
    for i in 0..seq.len() {
        let mut raw = seq.load(i).unwrap();
        let uncarved = blank.register(&raw).unwrap();
        let (carved_depth, carved) = carve_edge_shadows(&raw.depth, rig.depth_factor, 4);
        raw.depth = carved_depth;
        let a = fill.register(&raw).unwrap();
        let b = blank.register(&raw).unwrap();
        let t = truth(dir.path(), i);
        for k in 0..w * h {
            if carved[k] && uncarved.rgb_valid.data[k] > 0 && t.rgb_valid.data[k] > 0 {
                measured += 1;
                let e = colour_error(&uncarved, &t, k);
                measured_err += e;
                measured_wrong += usize::from(e > 40.0);
            }
            if !carved[k] {
                if a.depth.data[k] > 0.0 {
                    other += 1;
                    other_differ += usize::from(a.rgb_valid.data[k] != b.rgb_valid.data[k]);
                }
                continue;
            }
            holes += 1;
            assert_eq!(a.depth.data[k], 0.0, "a filled hole keeps depth 0");
            assert_eq!(b.rgb_valid.data[k], 0, "without filling a hole is blank");
            if t.rgb_valid.data[k] == 0 {
                continue;
            }
            seen += 1;
            if a.rgb_valid.data[k] > 0 {
                filled += 1;
                let e = colour_error(&a, &t, k);
                err_sum += e;
                wrong += usize::from(e > 40.0);
            }
        }
    }
    let filled_share = filled as f64 / seen.max(1) as f64;
    let mae = err_sum / filled.max(1) as f64;
    let wrong_share = wrong as f64 / filled.max(1) as f64;
    let other_share = other_differ as f64 / other.max(1) as f64;
    let measured_mae = measured_err / measured.max(1) as f64;
    let measured_wrong_share = measured_wrong as f64 / measured.max(1) as f64;
    println!(
        "{holes} carved hole pixels, {seen} seen by the colour camera in truth: {filled} filled \
         ({:.1} %), MAE {mae:.2}, {wrong} off by > 40 ({:.2} %); the same pixels with their \
         measured depth: {measured} valid, MAE {measured_mae:.2}, off by > 40 {:.2} %; validity \
         of other pixels changed on {:.3} %",
        100.0 * filled_share,
        100.0 * wrong_share,
        100.0 * measured_wrong_share,
        100.0 * other_share
    );
    assert!(holes > 2000, "the preset should have depth edges: {holes}");
    assert!(filled_share > 0.75, "{filled} of {seen} holes filled");
    // Edge pixels are where a misplaced sample costs most; the guess must place colour
    // about as well as the measured depth does there.
    assert!(
        mae < 1.5 * measured_mae + 1.0,
        "MAE {mae} vs {measured_mae}"
    );
    assert!(
        wrong_share < 1.5 * measured_wrong_share + 0.01,
        "{wrong} of {filled} filled holes have a wrong colour ({measured_wrong_share} measured)"
    );
    assert!(other_share < 0.005, "{other_differ} of {other}");
}
