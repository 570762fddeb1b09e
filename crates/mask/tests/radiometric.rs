//! Masks of radiometric (16-bit, °C) and automatic-gain (8-bit AGC) thermal images on
//! synthetic sequences, against the true person masks, with the room at 18, 23 and 28 °C.
//!
//! The quick tests run one seed per case; `sweep_over_seeds_and_rooms` (ignored: about 15
//! minutes on two cores) runs three seeds and prints the spread.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use rdh_core::image::{GrayImage, Image};
use rdh_core::sequence::read_gray_png;
use rdh_core::{RdhFrame, Rig, Sequence, SequenceOptions, ThermalPolarity};
use rdh_mask::{AutoBand, FrameBand, HumanMask, MaskSettings, Masker, PERSON};
use rdh_register::{RegisterOptions, Registrar};
use rdh_synth::world::{Preset, RigChoice, SequenceConfig, ThermalOutput, Timing};
use std::path::Path;

#[derive(Debug, Clone, Copy)]
struct Case {
    preset: Preset,
    rig: RigChoice,
    seed: u64,
    room: Option<f64>,
    output: ThermalOutput,
    polarity: ThermalPolarity,
    range: [f64; 2],
}

impl Case {
    fn new(preset: Preset, rig: RigChoice) -> Case {
        Case {
            preset,
            rig,
            seed: 1,
            room: None,
            output: ThermalOutput::Radiometric16,
            polarity: ThermalPolarity::BlackHot,
            range: rdh_synth::world::DEFAULT_THERMAL_RANGE,
        }
    }

    fn name(&self) -> String {
        format!(
            "{} / {} seed {} room {} {:?} {:?}",
            self.preset.name(),
            self.rig.name(),
            self.seed,
            self.room.map_or("22 (layout)".into(), |r| format!("{r}")),
            self.output,
            self.polarity
        )
    }
}

/// A rendered case: registered frames, radiometric counts (empty for 8-bit), true masks,
/// and the true hot-object pixels (surfaces at 36 °C or more, and 2 px around them).
struct Rendered {
    rig: Rig,
    frames: Vec<RdhFrame>,
    counts: Vec<Image<u16>>,
    truth: Vec<GrayImage>,
    /// Where the thermal camera truly sees the depth pixel's surface (the synthetic truth).
    visible: Vec<GrayImage>,
    hot: Vec<Vec<bool>>,
}

/// Frames one second apart, so people move through the views.
fn render(dir: &Path, case: &Case, frames: usize) -> Rendered {
    let mut timing = Timing::synchronous();
    timing.fps = 1.0;
    let config = SequenceConfig {
        preset: case.preset,
        frames,
        seed: case.seed,
        rig: case.rig,
        timing,
        thermal_output: case.output,
        room_temperature: case.room,
        polarity: case.polarity,
        thermal_range: case.range,
        ..SequenceConfig::default()
    };
    rdh_synth::write_sequence(&config, dir, false, &|_| {}).unwrap();
    let seq = Sequence::open(dir, &SequenceOptions::default()).unwrap();
    let rig = seq.rig.unwrap();
    let truth_list = std::fs::read_to_string(dir.join("truth.txt")).unwrap();
    let rows: Vec<Vec<&str>> = truth_list
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split_whitespace().collect())
        .collect();
    let mut reg = Registrar::new(&rig, &RegisterOptions::default()).unwrap();
    let mut out = Rendered {
        rig,
        frames: Vec::new(),
        counts: Vec::new(),
        truth: Vec::new(),
        visible: Vec::new(),
        hot: Vec::new(),
    };
    for (i, row) in rows.iter().enumerate() {
        let raw = seq.load(i).unwrap();
        let mut counts = Image::new(0, 0, 1);
        out.frames
            .push(reg.register_radiometric(&raw, &mut counts).unwrap());
        out.counts.push(counts);
        out.truth.push(read_gray_png(&dir.join(row[1])).unwrap());
        // Noise-free registered grey over the fixed range: black-hot 0 (or white-hot 255) is
        // at or above its top, 36 °C by default, which no person reaches.
        let grey = read_gray_png(&dir.join(row[5])).unwrap();
        let valid = read_gray_png(&dir.join(row[6])).unwrap();
        let top = match case.polarity {
            ThermalPolarity::BlackHot => 0,
            ThermalPolarity::WhiteHot => 255,
        };
        let (w, h) = (grey.width, grey.height);
        let core: Vec<bool> = grey
            .data
            .iter()
            .zip(&valid.data)
            .map(|(g, v)| *v > 0 && *g == top)
            .collect();
        let mut hot = vec![false; w * h];
        for y in 0..h {
            for x in 0..w {
                if core[y * w + x] {
                    for yy in y.saturating_sub(2)..(y + 3).min(h) {
                        for xx in x.saturating_sub(2)..(x + 3).min(w) {
                            hot[yy * w + xx] = true;
                        }
                    }
                }
            }
        }
        out.hot.push(hot);
        out.visible.push(valid);
    }
    out
}

#[derive(Debug, Default, Clone, Copy)]
struct Score {
    inter: usize,
    union: usize,
    /// Intersection and union over the covered pixels that the thermal camera truly sees
    /// (registration also calls covered some pixels hidden from the thermal camera behind
    /// people too close for the depth camera, which then show the person's temperature).
    visible: [usize; 2],
    false_positive: usize,
    hot_false_positive: usize,
    frames: usize,
}

impl Score {
    fn iou(&self) -> f64 {
        self.inter as f64 / self.union.max(1) as f64
    }
    fn visible_iou(&self) -> f64 {
        self.visible[0] as f64 / self.visible[1].max(1) as f64
    }
    fn fp_per_frame(&self) -> f64 {
        self.false_positive as f64 / self.frames.max(1) as f64
    }
    fn hot_fp_per_frame(&self) -> f64 {
        self.hot_false_positive as f64 / self.frames.max(1) as f64
    }
}

// One index walks five images of the same size side by side.
#[allow(clippy::needless_range_loop)]
fn score(r: &Rendered, masks: &[HumanMask]) -> Score {
    let mut s = Score::default();
    let truths = r.truth.iter().zip(&r.visible).zip(&r.hot);
    for ((f, m), ((t, visible), hot)) in r.frames.iter().zip(masks).zip(truths) {
        for i in 0..m.mask.data.len() {
            let p = m.mask.data[i] == PERSON;
            let truth = t.data[i] > 0;
            if f.thermal_valid.data[i] > 0 {
                s.inter += (p && truth) as usize;
                s.union += (p || truth) as usize;
                if visible.data[i] > 0 {
                    s.visible[0] += (p && truth) as usize;
                    s.visible[1] += (p || truth) as usize;
                }
            }
            s.false_positive += (p && !truth) as usize;
            s.hot_false_positive += (p && !truth && hot[i]) as usize;
        }
        s.frames += 1;
    }
    s
}

/// The silhouettes as detected (no safety margin), as the 8-bit tests measure them.
fn detected() -> MaskSettings {
    MaskSettings {
        safety_margin: 0,
        ..MaskSettings::default()
    }
}

fn radiometric_masks(r: &Rendered, settings: &MaskSettings) -> Vec<HumanMask> {
    let mut m = Masker::new(&r.rig, settings).unwrap();
    r.frames
        .iter()
        .zip(&r.counts)
        .map(|(f, c)| m.compute_radiometric(f, c).unwrap())
        .collect()
}

fn grey_masks(r: &Rendered, settings: &MaskSettings) -> Vec<HumanMask> {
    let mut m = Masker::new(&r.rig, settings).unwrap();
    r.frames.iter().map(|f| m.compute(f).unwrap()).collect()
}

fn bands(masks: &[HumanMask]) -> String {
    masks
        .iter()
        .map(|m| match m.band {
            FrameBand::Celsius {
                band: [a, b],
                background,
            } => format!("[{a:.1},{b:.1}] bg {:.1}", background.unwrap_or(f64::NAN)),
            FrameBand::Auto(low) => format!("auto {low:?}"),
            FrameBand::Grey(g) => format!("grey {g:?}"),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Radiometric IoU of the default °C band on one case.
fn radiometric_case(case: &Case, frames: usize) -> Score {
    let dir = tempfile::tempdir().unwrap();
    let r = render(dir.path(), case, frames);
    assert!(r.rig.thermal.unwrap().encoding.is_radiometric());
    let masks = radiometric_masks(&r, &detected());
    let s = score(&r, &masks);
    println!(
        "{}: default °C band IoU {:.3} (union {}; {:.3} where the thermal camera truly sees), \
         false-positive px/frame {:.0}; bands {}",
        case.name(),
        s.iou(),
        s.union,
        s.visible_iou(),
        s.fp_per_frame(),
        bands(&masks)
    );
    assert!(s.union > 2000, "people must be in the thermal view: {s:?}");
    s
}

/// Automatic band and the paper's fixed band on the same AGC frames.
fn agc_case(case: &Case, frames: usize) -> (Score, Score) {
    let dir = tempfile::tempdir().unwrap();
    let r = render(dir.path(), case, frames);
    let auto = MaskSettings {
        auto_band: Some(AutoBand::default()),
        ..detected()
    };
    let masks = grey_masks(&r, &auto);
    let a = score(&r, &masks);
    let p = score(&r, &grey_masks(&r, &detected()));
    println!(
        "{}: automatic band IoU {:.3} (union {}, {:.3} where the thermal camera truly sees, fp \
         px/frame {:.0}), paper band [22, 95] IoU {:.3} ({:.3}, fp px/frame {:.0}); bands {}",
        case.name(),
        a.iou(),
        a.union,
        a.visible_iou(),
        a.fp_per_frame(),
        p.iou(),
        p.visible_iou(),
        p.fp_per_frame(),
        bands(&masks)
    );
    assert!(a.union > 2000, "people must be in the thermal view: {a:?}");
    (a, p)
}

#[test]
fn default_celsius_band_finds_people_whatever_the_room_temperature() {
    for (preset, rig) in [
        (Preset::WalkingXyz, RigChoice::Paper),
        (Preset::Crowded, RigChoice::WideThermal),
    ] {
        for room in [18.0, 23.0, 28.0] {
            let case = Case {
                room: Some(room),
                ..Case::new(preset, rig)
            };
            let s = radiometric_case(&case, 4);
            assert!(s.visible_iou() >= 0.9, "{}: {s:?}", case.name());
            // Crowded has people nearer than the depth camera's 0.5 m, whose parallax makes
            // wall pixels beside them read warm: the mask must call those unknown, not people.
            assert!(s.iou() >= 0.9, "{}: {s:?}", case.name());
        }
    }
}

#[test]
fn automatic_band_follows_agc_in_both_polarities() {
    for (preset, rig) in [
        (Preset::WalkingXyz, RigChoice::Paper),
        (Preset::Crowded, RigChoice::WideThermal),
    ] {
        for polarity in [ThermalPolarity::BlackHot, ThermalPolarity::WhiteHot] {
            let case = Case {
                output: ThermalOutput::Auto8,
                polarity,
                ..Case::new(preset, rig)
            };
            let (auto, paper) = agc_case(&case, 4);
            assert!(auto.iou() >= 0.85, "{}: {auto:?}", case.name());
            assert!(auto.visible_iou() >= 0.85, "{}: {auto:?}", case.name());
            // The paper's band assumes a fixed 20–36 °C mapping that AGC does not keep.
            assert!(auto.iou() > paper.iou(), "{auto:?} {paper:?}");
        }
    }
}

#[test]
fn hot_objects_are_not_people_in_radiometric_images() {
    let frames = 4;
    let case = Case::new(Preset::WarmDistractors, RigChoice::WideThermal);
    let dir = tempfile::tempdir().unwrap();
    let r = render(dir.path(), &case, frames);
    let celsius = score(&r, &radiometric_masks(&r, &MaskSettings::default()));
    // The paper's grey band on the same scene, with the paper camera's fixed 20–45 °C range
    // (where [22, 95] is 35.7–42.8 °C) and with the synthetic default 20–36 °C.
    let hot_in_view: usize = r
        .hot
        .iter()
        .zip(&r.frames)
        .map(|(h, f)| {
            h.iter()
                .zip(&f.thermal_valid.data)
                .filter(|(h, v)| **h && **v > 0)
                .count()
        })
        .sum();
    let mut greys = Vec::new();
    for (output, range) in [
        (ThermalOutput::Auto8, [20.0, 36.0]),
        (ThermalOutput::Fixed8, [20.0, 45.0]),
        (ThermalOutput::Fixed8, [20.0, 36.0]),
        (ThermalOutput::Fixed8, [20.0, 60.0]),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let grey_case = Case {
            output,
            range,
            ..case
        };
        let mut g = render(dir.path(), &grey_case, frames);
        // The same scene and frames: the hot objects' pixels from the radiometric truth (the
        // 8-bit truth only knows what lies above its own range's top).
        g.hot.clone_from(&r.hot);
        greys.push(score(&g, &grey_masks(&g, &MaskSettings::default())));
    }
    println!(
        "warm_distractors / wide_thermal: {:.0} px/frame of the 48 °C radiator and 40 °C lamp \
         (and 2 px around) in the thermal view; false positives there per frame: default °C band \
         {:.1} (all false positives {:.0}); paper grey band [22, 95] on an AGC camera {:.1} (all \
         {:.0}), on a fixed 20–45 °C camera {:.1} (all {:.0}), on a fixed 20–36 °C camera {:.1} \
         (all {:.0}), on a fixed 20–60 °C camera {:.1} (all {:.0}); °C band IoU {:.3} ({:.3} \
         where the thermal camera truly sees)",
        hot_in_view as f64 / frames as f64,
        celsius.hot_fp_per_frame(),
        celsius.fp_per_frame(),
        greys[0].hot_fp_per_frame(),
        greys[0].fp_per_frame(),
        greys[1].hot_fp_per_frame(),
        greys[1].fp_per_frame(),
        greys[2].hot_fp_per_frame(),
        greys[2].fp_per_frame(),
        greys[3].hot_fp_per_frame(),
        greys[3].fp_per_frame(),
        celsius.iou(),
        celsius.visible_iou()
    );
    assert!(
        hot_in_view > 1000 * frames,
        "the hot objects must be in view"
    );
    // The °C band leaves them out whatever the camera; the grey band leaves them out on the
    // cameras whose range puts 40–48 °C outside [22, 95] (AGC, 20–45, 20–36 °C: it then
    // misses people instead) and masks the radiator on a 20–60 °C one ([22, 95] = 45.1–56.5 °C).
    assert!(celsius.hot_fp_per_frame() <= 5.0, "{celsius:?}");
    assert!(
        greys[3].hot_fp_per_frame() > 100.0,
        "the paper band should mask the radiator on a 20–60 °C camera: {greys:?}"
    );
    assert!(
        5.0 * celsius.hot_fp_per_frame() <= greys[3].hot_fp_per_frame(),
        "{celsius:?} {greys:?}"
    );
    assert!(celsius.visible_iou() >= 0.85, "{celsius:?}");
}

#[test]
#[ignore = "sweep: 3 seeds x 3 rooms x 2 presets radiometric, 3 seeds x 2 polarities x 2 presets AGC (about 15 min)"]
fn sweep_over_seeds_and_rooms() {
    let mut rows = Vec::new();
    for (preset, rig) in [
        (Preset::WalkingXyz, RigChoice::Paper),
        (Preset::Crowded, RigChoice::WideThermal),
    ] {
        for seed in 1..=3 {
            for room in [18.0, 23.0, 28.0] {
                let case = Case {
                    seed,
                    room: Some(room),
                    ..Case::new(preset, rig)
                };
                let s = radiometric_case(&case, 6);
                rows.push(format!("{}: IoU {:.3}", case.name(), s.iou()));
            }
            for polarity in [ThermalPolarity::BlackHot, ThermalPolarity::WhiteHot] {
                let case = Case {
                    seed,
                    output: ThermalOutput::Auto8,
                    polarity,
                    ..Case::new(preset, rig)
                };
                let (a, p) = agc_case(&case, 6);
                rows.push(format!(
                    "{}: auto IoU {:.3}, paper band IoU {:.3}",
                    case.name(),
                    a.iou(),
                    p.iou()
                ));
            }
        }
    }
    for r in &rows {
        println!("{r}");
    }
}
