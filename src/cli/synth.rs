//! `rdhslam synth`: render a synthetic RDH sequence or calibration set with ground truth.

use super::progress::Progress;
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use rdh_core::ThermalPolarity;
use rdh_synth::world::{Preset, RigChoice, SequenceConfig, ThermalOutput, Timing};
use rdh_synth::CalibrationConfig;
use std::path::PathBuf;
use std::time::Instant;

/// Motion and people presets (after the TUM RGB-D benchmark's dynamic sequences).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum PresetArg {
    /// No people; gentle handheld translation.
    Static,
    /// Three people walking slowly 0.9–1.7 m in front of the camera; it translates along its axes.
    WalkingXyz,
    /// The walkers of walking_xyz; the camera moves on a half sphere of 0.45 m radius.
    WalkingHalfsphere,
    /// The walkers of walking_xyz; the camera rotates about its three axes.
    WalkingRpy,
    /// Two people sitting at a table, gesturing; the camera translates.
    Sitting,
    /// A 21.5 m loop around a 10 x 8 m room, back past the start and 5 m on into a second lap.
    Loop,
    /// Two walkers plus warm objects: radiator 48 °C, monitor 33 °C, lamp 40 °C.
    WarmDistractors,
    /// Four people walking close to the camera (30–50 % of the image).
    Crowded,
}

impl PresetArg {
    fn preset(self) -> Preset {
        match self {
            PresetArg::Static => Preset::Static,
            PresetArg::WalkingXyz => Preset::WalkingXyz,
            PresetArg::WalkingHalfsphere => Preset::WalkingHalfsphere,
            PresetArg::WalkingRpy => Preset::WalkingRpy,
            PresetArg::Sitting => Preset::Sitting,
            PresetArg::Loop => Preset::Loop,
            PresetArg::WarmDistractors => Preset::WarmDistractors,
            PresetArg::Crowded => Preset::Crowded,
        }
    }
}

/// Which rig to render with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum RigArg {
    /// The paper's Kinect V2 + FLIR T1040 (narrow 26° x 20° thermal view).
    Paper,
    /// The paper's rig with a wide thermal lens covering most of the depth camera's view.
    WideThermal,
}

/// Thermal grey-value polarity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum PolarityArg {
    /// Hot is dark (the FLIR T1040 default and the paper's mode).
    BlackHot,
    /// Hot is bright.
    WhiteHot,
}

/// What a thermal pixel is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum ThermalArg {
    /// 8-bit grey video (see --thermal-agc).
    Agc8,
    /// 16-bit PNG counts of 0.01 K (FLIR TemperatureLinear): exact temperatures.
    Radiometric16,
}

/// How 8-bit thermal video maps temperature to grey.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum AgcArg {
    /// The fixed --thermal-range.
    Fixed,
    /// Automatic gain: each frame stretched over its own minimum to maximum, smoothed over
    /// frames.
    Auto,
}

/// Arguments of `rdhslam synth`.
#[derive(Debug, Args)]
#[command(after_help = "\
Output (sequence): rgb/ depth/ thermal/ with rgb.txt depth.txt thermal.txt, calibration.yaml,
truth.yaml, groundtruth.txt (depth camera, TUM), groundtruth_rgb.txt, groundtruth_thermal.txt,
mask/ + mask.txt (true person masks, depth frame), depth_true/, registered_rgb/,
registered_rgb_valid/, registered_thermal/, registered_thermal_valid/ + truth.txt,
people.jsonl (body parts per frame, world coordinates), synth.json.
Output (--calibration): rgb/ ir/ thermal/ depth/ (one image per view, same names), views.txt,
board.yaml, truth.yaml (true rig + board_poses), views.json (true corner pixels).
The same seed and options give byte-identical files.")]
pub struct SynthArgs {
    /// Output folder (created; must be empty unless --force).
    pub out: PathBuf,
    /// Motion and people preset.
    #[arg(long, value_enum, default_value_t = PresetArg::WalkingXyz)]
    pub preset: PresetArg,
    /// Number of frames per stream (sequence length; at --fps frames per second).
    #[arg(long, default_value_t = 300)]
    pub frames: usize,
    /// Seed of everything random (room, people, motion phases, noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Image scale: 1 renders the cameras' full resolution (RGB 1920x1080, depth 512x424,
    /// thermal 1024x768); 0.25 renders quarter-size images with scaled intrinsics (fast tests).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
    /// Rig: the paper's, or one with a wide thermal lens.
    #[arg(long, value_enum, default_value_t = RigArg::Paper)]
    pub rig: RigArg,
    /// Rate multiplier of the camera motion (the loop preset always walks its loop plus 5 m).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Number of people, 0–4 (default: the preset's).
    #[arg(long)]
    pub people: Option<usize>,
    /// Frames per second of every stream.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Render all streams at the same instants (no offsets, no jitter).
    #[arg(long)]
    pub sync: bool,
    /// Thermal mapping range `MIN,MAX` in °C (grey ends). The default 20,36 puts people
    /// (skin 34 °C, clothing 30.5–32 °C) in the paper's band [22, 95]; 20,45 is the paper's
    /// measuring range.
    #[arg(long, value_name = "MIN,MAX", default_value = "20,36")]
    pub thermal_range: String,
    /// Thermal polarity (8-bit output).
    #[arg(long, value_enum, default_value_t = PolarityArg::BlackHot)]
    pub thermal_polarity: PolarityArg,
    /// What the thermal camera writes: 8-bit video or 16-bit radiometric counts.
    #[arg(long, value_enum, default_value_t = ThermalArg::Agc8)]
    pub thermal: ThermalArg,
    /// Gain of 8-bit thermal video: the fixed --thermal-range or automatic per frame.
    #[arg(long, value_enum, default_value_t = AgcArg::Fixed)]
    pub thermal_agc: AgcArg,
    /// Room temperature in °C: walls, floor, furniture and people's surfaces move with it
    /// (default: the room as built, about 22 °C).
    #[arg(long, value_name = "C")]
    pub room_temperature: Option<f64>,
    /// Render a calibration set of the heated hollow chessboard (7x4 squares of 30 mm) instead
    /// of a sequence.
    #[arg(long)]
    pub calibration: bool,
    /// Number of board views with --calibration.
    #[arg(long, default_value_t = 40)]
    pub views: usize,
    /// Overwrite the files of a previous run in OUT.
    #[arg(long)]
    pub force: bool,
}

fn range(text: &str) -> Result<[f64; 2]> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .with_context(|| format!("--thermal-range `{text}`: expected `MIN,MAX` in °C"))?;
    match v[..] {
        [a, b] if a.is_finite() && b.is_finite() && b > a => Ok([a, b]),
        _ => bail!("--thermal-range `{text}`: expected two increasing temperatures `MIN,MAX`"),
    }
}

fn progress_bar(total: usize, quiet: bool, what: &str) -> Progress {
    Progress::new(what, "frames", total, quiet)
}

/// Run `rdhslam synth`.
pub fn run(args: &SynthArgs, quiet: bool) -> Result<()> {
    let thermal_range = range(&args.thermal_range)?;
    let polarity = match args.thermal_polarity {
        PolarityArg::BlackHot => ThermalPolarity::BlackHot,
        PolarityArg::WhiteHot => ThermalPolarity::WhiteHot,
    };
    let rig = match args.rig {
        RigArg::Paper => RigChoice::Paper,
        RigArg::WideThermal => RigChoice::WideThermal,
    };
    let thermal_output = match (args.thermal, args.thermal_agc) {
        (ThermalArg::Radiometric16, AgcArg::Auto) => {
            bail!("--thermal-agc auto applies to 8-bit video, not to --thermal radiometric16")
        }
        (ThermalArg::Radiometric16, AgcArg::Fixed) => ThermalOutput::Radiometric16,
        (ThermalArg::Agc8, AgcArg::Fixed) => ThermalOutput::Fixed8,
        (ThermalArg::Agc8, AgcArg::Auto) => ThermalOutput::Auto8,
    };
    let start = Instant::now();
    if args.calibration {
        if thermal_output != ThermalOutput::Fixed8 || args.room_temperature.is_some() {
            bail!(
                "--thermal, --thermal-agc and --room-temperature apply to sequences, not to \
                 --calibration"
            );
        }
        let config = CalibrationConfig {
            views: args.views,
            seed: args.seed,
            scale: args.scale,
            rig,
            thermal_range,
            polarity,
            ..CalibrationConfig::default()
        };
        let bar = progress_bar(args.views, quiet, "calibration views");
        let views = rdh_synth::write_calibration_set(&config, &args.out, args.force, &|n| {
            bar.set_position(n)
        })
        .with_context(|| format!("rendering the calibration set into {}", args.out.display()))?;
        bar.finish();
        if !quiet {
            println!(
                "wrote {} calibration views to {} in {:.1} s",
                views.len(),
                args.out.display(),
                start.elapsed().as_secs_f64()
            );
        }
        return Ok(());
    }
    let mut timing = if args.sync {
        Timing::synchronous()
    } else {
        Timing::default()
    };
    timing.fps = args.fps;
    let config = SequenceConfig {
        preset: args.preset.preset(),
        frames: args.frames,
        seed: args.seed,
        scale: args.scale,
        rig,
        speed: args.speed,
        people: args.people,
        timing,
        thermal_range,
        polarity,
        thermal_output,
        room_temperature: args.room_temperature,
        ..SequenceConfig::default()
    };
    let bar = progress_bar(args.frames, quiet, config.preset.name());
    let stop = super::signals::install()?;
    let summary = rdh_synth::write_sequence_until(
        &config,
        &args.out,
        args.force,
        &|n| bar.set_position(n),
        &|| stop.is_requested(),
    )
    .with_context(|| format!("rendering the sequence into {}", args.out.display()))?;
    bar.finish();
    if summary.frames < args.frames {
        if let Some(signal) = stop.signal() {
            return Err(super::signals::Interrupted {
                signal,
                kept: format!(
                    "wrote the first {} of {} frames to {} (a complete, shorter sequence)",
                    summary.frames,
                    args.frames,
                    args.out.display()
                ),
            }
            .into());
        }
    }
    if !quiet {
        println!(
            "wrote {} frames ({}) to {} in {:.1} s: camera path {:.2} m, people on {:.1} % of the \
             depth image (max {:.1} %), valid depth {:.1} %",
            summary.frames,
            config.preset.name(),
            args.out.display(),
            start.elapsed().as_secs_f64(),
            summary.path_length,
            100.0 * summary.mean_person_share,
            100.0 * summary.max_person_share,
            100.0 * summary.mean_valid_depth
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Wrapper {
        #[command(flatten)]
        args: SynthArgs,
    }

    #[test]
    fn arguments_parse_with_defaults_and_ranges_are_checked() {
        let w = Wrapper::try_parse_from([
            "synth",
            "out",
            "--preset",
            "warm_distractors",
            "--rig",
            "wide_thermal",
        ])
        .unwrap();
        assert_eq!(w.args.preset.preset(), Preset::WarmDistractors);
        assert_eq!(w.args.rig, RigArg::WideThermal);
        assert_eq!(w.args.frames, 300);
        assert_eq!(range(&w.args.thermal_range).unwrap(), [20.0, 36.0]);
        assert_eq!(range("20,45").unwrap(), [20.0, 45.0]);
        assert!(range("45,20").is_err());
        assert!(range("20").is_err());
        assert!(Wrapper::try_parse_from(["synth", "out", "--preset", "nope"]).is_err());
    }

    #[test]
    fn every_preset_name_matches_the_library() {
        for p in PresetArg::value_variants() {
            let name = p.to_possible_value().unwrap().get_name().to_string();
            assert_eq!(Preset::parse(&name), Some(p.preset()), "{name}");
        }
    }

    #[test]
    fn radiometric_and_agc_sequences_are_written() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("seq");
        let o = out.to_str().unwrap();
        let tiny = ["--frames", "1", "--scale", "0.1", "--preset", "static"];
        let w = Wrapper::try_parse_from(
            [
                &[
                    "synth",
                    o,
                    "--thermal",
                    "radiometric16",
                    "--room-temperature",
                    "28",
                ][..],
                &tiny,
            ]
            .concat(),
        )
        .unwrap();
        run(&w.args, true).unwrap();
        let seq = rdh_core::Sequence::open(&out, &rdh_core::SequenceOptions::default()).unwrap();
        let t = seq.rig.unwrap().thermal.unwrap();
        assert!(t.encoding.is_radiometric());
        let Some(rdh_core::ThermalImage::Counts16(img)) = seq.load(0).unwrap().thermal else {
            panic!("a radiometric sequence has 16-bit thermal images");
        };
        // A static room at 28 °C: the walls' counts are 0.01 K, about 301 K.
        let mut v: Vec<u16> = img.data.iter().copied().filter(|c| *c > 0).collect();
        v.sort_unstable();
        let median = t.encoding.celsius_of_count(v[v.len() / 2]).unwrap();
        assert!((median - 28.0).abs() < 1.5, "median {median} °C");
        let w = Wrapper::try_parse_from(
            [
                &[
                    "synth",
                    o,
                    "--thermal",
                    "radiometric16",
                    "--thermal-agc",
                    "auto",
                ][..],
                &tiny,
            ]
            .concat(),
        )
        .unwrap();
        assert!(run(&w.args, true).is_err());
        let w = Wrapper::try_parse_from(
            [&["synth", o, "--thermal-agc", "auto", "--force"][..], &tiny].concat(),
        )
        .unwrap();
        run(&w.args, true).unwrap();
        let seq = rdh_core::Sequence::open(&out, &rdh_core::SequenceOptions::default()).unwrap();
        let Some(rdh_core::ThermalImage::Grey8(img)) = seq.load(0).unwrap().thermal else {
            panic!("AGC video is 8-bit");
        };
        // Stretched over its own range: both grey ends are used.
        let (lo, hi) = (
            img.data.iter().min().unwrap(),
            img.data.iter().max().unwrap(),
        );
        assert!(*lo <= 3 && *hi >= 252, "{lo}..{hi}");
    }

    #[test]
    fn a_tiny_sequence_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("seq");
        let w = Wrapper::try_parse_from([
            "synth",
            out.to_str().unwrap(),
            "--frames",
            "2",
            "--scale",
            "0.1",
            "--preset",
            "static",
        ])
        .unwrap();
        run(&w.args, true).unwrap();
        assert!(out.join("groundtruth.txt").is_file());
        let again = run(&w.args, true).unwrap_err();
        assert!(format!("{again:#}").contains("--force"), "{again:#}");
    }
}
