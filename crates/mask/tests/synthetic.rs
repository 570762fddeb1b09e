//! Human masks on synthetic sequences against the true person masks.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use rdh_core::image::GrayImage;
use rdh_core::sequence::read_gray_png;
use rdh_core::{RdhFrame, Rig, Sequence, SequenceOptions, ThermalPolarity};
use rdh_mask::{
    human_mask, MaskError, MaskSettings, Masker, ShapeCheck, UnknownPolicy, PERSON, UNKNOWN,
};
use rdh_register::{RegisterOptions, Registrar};
use rdh_synth::world::{Preset, RigChoice, SequenceConfig, Timing};
use std::path::Path;

/// Frames one second apart so people move through the views.
fn synth(dir: &Path, preset: Preset, rig: RigChoice, frames: usize) -> (Sequence, Vec<GrayImage>) {
    let mut timing = Timing::synchronous();
    timing.fps = 1.0;
    let config = SequenceConfig {
        preset,
        frames,
        scale: 1.0,
        rig,
        timing,
        ..SequenceConfig::default()
    };
    rdh_synth::write_sequence(&config, dir, false, &|_| {}).unwrap();
    let seq = Sequence::open(dir, &SequenceOptions::default()).unwrap();
    let text = std::fs::read_to_string(dir.join("mask.txt")).unwrap();
    let masks = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| read_gray_png(&dir.join(l.split_whitespace().nth(1).unwrap())).unwrap())
        .collect();
    (seq, masks)
}

fn registered(seq: &Sequence) -> Vec<RdhFrame> {
    let mut reg = Registrar::new(seq.rig.as_ref().unwrap(), &RegisterOptions::default()).unwrap();
    (0..seq.len())
        .map(|i| reg.register(&seq.load(i).unwrap()).unwrap())
        .collect()
}

/// Truth pixels of person components (4-connected) that touch the covered area.
fn seen_people(truth: &[bool], covered: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut label = vec![0usize; w * h];
    let mut touches = vec![false];
    let mut next = 0;
    for s in 0..w * h {
        if !truth[s] || label[s] != 0 {
            continue;
        }
        next += 1;
        touches.push(false);
        let mut stack = vec![s];
        label[s] = next;
        while let Some(i) = stack.pop() {
            touches[next] |= covered[i];
            let (x, y) = (i % w, i / w);
            let mut push = |j: usize| {
                if truth[j] && label[j] == 0 {
                    label[j] = next;
                    stack.push(j);
                }
            };
            if x > 0 {
                push(i - 1);
            }
            if x + 1 < w {
                push(i + 1);
            }
            if y > 0 {
                push(i - w);
            }
            if y + 1 < h {
                push(i + w);
            }
        }
    }
    label.iter().map(|l| *l > 0 && touches[*l]).collect()
}

#[derive(Debug, Default)]
struct Iou {
    covered: [usize; 2],
    whole: [usize; 2],
    seen: [usize; 2],
    false_positive: usize,
    frames: usize,
    coverage: f64,
}

impl Iou {
    fn ratio(p: [usize; 2]) -> f64 {
        p[0] as f64 / p[1].max(1) as f64
    }
}

fn evaluate(rig: &Rig, frames: &[RdhFrame], truth: &[GrayImage], settings: &MaskSettings) -> Iou {
    let mut masker = Masker::new(rig, settings).unwrap();
    let mut r = Iou::default();
    for (f, t) in frames.iter().zip(truth) {
        let m = masker.compute(f).unwrap();
        let (w, h) = (m.mask.width, m.mask.height);
        let covered: Vec<bool> = f.thermal_valid.data.iter().map(|v| *v > 0).collect();
        let truth: Vec<bool> = t.data.iter().map(|v| *v > 0).collect();
        let seen = seen_people(&truth, &covered, w, h);
        for i in 0..w * h {
            let p = m.mask.data[i] == PERSON;
            let add = |acc: &mut [usize; 2], a: bool, b: bool| {
                acc[0] += (a && b) as usize;
                acc[1] += (a || b) as usize;
            };
            if covered[i] {
                add(&mut r.covered, p, truth[i]);
            }
            add(&mut r.whole, p, truth[i]);
            add(&mut r.seen, p, seen[i]);
            r.false_positive += (p && !truth[i]) as usize;
        }
        r.frames += 1;
        r.coverage += m.covered_share;
    }
    r.coverage /= r.frames.max(1) as f64;
    r
}

fn report(name: &str, r: &Iou) {
    println!(
        "{name}: coverage {:.1} %, IoU covered {:.3} (union {}), whole frame {:.3}, whole frame on \
         people that touch the thermal view {:.3}, false-positive pixels per frame {:.0}",
        100.0 * r.coverage,
        Iou::ratio(r.covered),
        r.covered[1],
        Iou::ratio(r.whole),
        Iou::ratio(r.seen),
        r.false_positive as f64 / r.frames.max(1) as f64
    );
}

#[test]
fn masks_match_the_truth_on_walking_presets() {
    for (preset, rig_choice) in [
        (Preset::WalkingXyz, RigChoice::Paper),
        (Preset::WalkingHalfsphere, RigChoice::Paper),
        (Preset::WalkingXyz, RigChoice::WideThermal),
        (Preset::WalkingHalfsphere, RigChoice::WideThermal),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let (seq, truth) = synth(dir.path(), preset, rig_choice, 8);
        let rig = seq.rig.unwrap();
        let frames = registered(&seq);
        // The IoU is that of the detected silhouettes: the safety margin deliberately masks
        // 2 px beyond them (reported too, not asserted).
        let detected = MaskSettings {
            safety_margin: 0,
            ..MaskSettings::default()
        };
        let r = evaluate(&rig, &frames, &truth, &detected);
        report(&format!("{} / {}", preset.name(), rig_choice.name()), &r);
        let with_margin = evaluate(&rig, &frames, &truth, &MaskSettings::default());
        report(
            &format!(
                "{} / {} with the 2 px safety margin",
                preset.name(),
                rig_choice.name()
            ),
            &with_margin,
        );
        let no_grow = MaskSettings {
            grow: None,
            ..detected
        };
        let r0 = evaluate(&rig, &frames, &truth, &no_grow);
        report(
            &format!("{} / {} without growing", preset.name(), rig_choice.name()),
            &r0,
        );
        assert!(
            r.covered[1] > 2000,
            "people must be in the thermal view: {r:?}"
        );
        assert!(Iou::ratio(r.covered) >= 0.9, "{r:?}");
        // With the narrow thermal view, growing masks the parts of people outside it.
        assert!(
            rig_choice == RigChoice::WideThermal || Iou::ratio(r.seen) > Iou::ratio(r0.seen),
            "growing must not hurt: {r:?} {r0:?}"
        );
        if rig_choice == RigChoice::WideThermal {
            assert!(Iou::ratio(r.seen) >= 0.85, "{r:?}");
        }
    }
}

#[test]
fn warm_distractor_false_positives_are_measured_and_reduced() {
    let dir = tempfile::tempdir().unwrap();
    let (seq, truth) = synth(
        dir.path(),
        Preset::WarmDistractors,
        RigChoice::WideThermal,
        8,
    );
    let rig = seq.rig.unwrap();
    let frames = registered(&seq);
    let plain = evaluate(&rig, &frames, &truth, &MaskSettings::default());
    let checked_settings = MaskSettings {
        shape_check: Some(ShapeCheck::default()),
        ..MaskSettings::default()
    };
    let checked = evaluate(&rig, &frames, &truth, &checked_settings);
    report("warm_distractors / wide_thermal, paper's pipeline", &plain);
    report(
        "warm_distractors / wide_thermal, with the shape check",
        &checked,
    );
    assert!(
        plain.false_positive > 0,
        "the preset should fool the plain threshold"
    );
    assert!(
        checked.false_positive <= plain.false_positive,
        "{plain:?} {checked:?}"
    );
    assert!(
        Iou::ratio(checked.seen) >= Iou::ratio(plain.seen) - 0.02,
        "{plain:?} {checked:?}"
    );
}

#[test]
fn polarity_unknown_policy_and_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (seq, _) = synth(dir.path(), Preset::WalkingXyz, RigChoice::WideThermal, 1);
    let rig = seq.rig.unwrap();
    let frame = registered(&seq).remove(0);
    let black = human_mask(&frame, &rig, &MaskSettings::default()).unwrap();
    assert!(black.person_pixels > 0);
    assert!(
        black.covered_share > 0.5 && black.covered_share < 1.0,
        "{}",
        black.covered_share
    );
    // The same scene in white-hot grey values gives the same mask.
    let mut white = frame.clone();
    for (g, v) in white.thermal.data.iter_mut().zip(&frame.thermal_valid.data) {
        if *v > 0 {
            *g = 255 - *g;
        }
    }
    let ws = MaskSettings {
        polarity: Some(ThermalPolarity::WhiteHot),
        ..MaskSettings::default()
    };
    let wm = human_mask(&white, &rig, &ws).unwrap();
    let differ = wm
        .mask
        .data
        .iter()
        .zip(&black.mask.data)
        .filter(|(a, b)| a != b)
        .count();
    assert!(differ * 200 < black.person_pixels, "{differ}");
    // A temperature band equivalent to the grey band (20–36 °C black-hot: [22, 95] grey is
    // 30.0–34.6 °C).
    let ts = MaskSettings {
        temperature_band: Some([30.0, 34.65]),
        ..MaskSettings::default()
    };
    let tm = human_mask(&frame, &rig, &ts).unwrap();
    let differ = tm
        .mask
        .data
        .iter()
        .zip(&black.mask.data)
        .filter(|(a, b)| a != b)
        .count();
    assert!(differ * 50 < black.person_pixels, "{differ}");
    // Unknown policies.
    let excl = black.exclusion();
    let unknown = black.mask.data.iter().filter(|v| **v == UNKNOWN).count();
    assert!(unknown > 0);
    assert_eq!(
        excl.data.iter().filter(|v| **v == 255).count(),
        unknown + black.person_pixels
    );
    let geo = human_mask(
        &frame,
        &rig,
        &MaskSettings {
            unknown_policy: UnknownPolicy::GeometricCheck,
            ..MaskSettings::default()
        },
    )
    .unwrap();
    assert_eq!(
        geo.exclusion().data.iter().filter(|v| **v == 255).count(),
        geo.person_pixels
    );
    // No thermal coverage at all (all-zero depth, or a rig without a thermal camera): all unknown.
    let mut empty = frame.clone();
    empty.depth.data.fill(0.0);
    empty.thermal.data.fill(0);
    empty.thermal_valid.data.fill(0);
    let m = human_mask(&empty, &rig, &MaskSettings::default()).unwrap();
    assert!(m.mask.data.iter().all(|v| *v == UNKNOWN));
    assert_eq!((m.covered_share, m.person_pixels), (0.0, 0));
    let mut no_thermal = rig;
    no_thermal.thermal = None;
    let m = human_mask(&empty, &no_thermal, &MaskSettings::default()).unwrap();
    assert!(m.mask.data.iter().all(|v| *v == UNKNOWN));
    let e = human_mask(&empty, &no_thermal, &ts).unwrap_err();
    assert!(matches!(e, MaskError::NoTemperatureMapping), "{e}");
    // Size mismatch.
    let mut small = frame.clone();
    small.thermal = GrayImage::new(10, 10, 1);
    let e = human_mask(&small, &rig, &MaskSettings::default()).unwrap_err();
    assert!(
        matches!(
            e,
            MaskError::Size {
                image: "thermal",
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("10x10"), "{e}");
    let bad = MaskSettings {
        grey_band: [100, 20],
        ..MaskSettings::default()
    };
    assert!(matches!(
        human_mask(&frame, &rig, &bad),
        Err(MaskError::Settings(_))
    ));
}
