//! `rdhslam mask`: thermal human masks in the depth frame (person 255, static 0, unknown 128)
//! with overlays to look at and a summary; with `--thermal-only`, masks of thermal images alone
//! in the thermal camera's frame, to check a camera and a band before a run
//! ([`crate::cli::mask_thermal`]).

use crate::cli::register::{prepare, progress_bar, rig_of};
use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use rdh_core::atomic::write_atomic;
use rdh_core::sequence::{write_gray_png, write_rgb_png};
use rdh_core::{Sequence, SequenceOptions, ThermalPolarity};
use rdh_mask::{
    overlay, AutoBand, FrameBand, GrowSettings, MaskSettings, Masker, ShapeCheck, UnknownPolicy,
};
use rdh_register::{RegisterOptions, Registrar};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Thermal polarity override.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum PolarityArg {
    /// Use the calibration file's polarity.
    Calibration,
    /// Hot is dark.
    BlackHot,
    /// Hot is bright.
    WhiteHot,
}

/// How SLAM should treat pixels without thermal coverage (recorded in the summary).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum UnknownArg {
    /// Use them as static.
    Static,
    /// Do not use them.
    Exclude,
    /// Use only features that pass a geometric consistency check.
    GeometricCheck,
}

/// Arguments of `rdhslam mask`.
#[derive(Debug, Args)]
#[command(after_help = "\
Output: mask/ (8-bit PNG in the depth frame: 255 person, 0 static, 128 unknown = no thermal
coverage), overlay/ (registered colour, persons red, unknown blue-dark), mask.txt and
overlay.txt (`timestamp path`), mask.json (settings, per frame: coverage share, person pixels,
components, band) and summary.txt.
Bands: 8-bit images use --band (black-hot grey values), --temperature-band (°C through the
calibration's range) or --auto-band; radiometric images (thermal_encoding: radiometric16) use
the default person band (3 K above the background up to 38 °C) or --temperature-band.
With --thermal-only IMAGES OUT: IMAGES is a folder of thermal images (8-bit PNG, or 16-bit
PNG/TIFF with --calibration or --kelvin-per-count), masked in the thermal camera's own frame
without depth; OUT gets mask/, overlay/ (the thermal image, persons red), histogram/ (the
frame's histogram with the band drawn), histogram.png (all frames), summary.txt.")]
pub struct MaskArgs {
    /// The sequence folder (with --thermal-only: a folder of thermal images).
    pub sequence: PathBuf,
    /// Output folder (created; must not exist or be empty unless --force).
    pub out: PathBuf,
    /// Calibration file to use instead of SEQUENCE/calibration.yaml.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Person band `LOW,HIGH` in black-hot grey values (mirrored for white-hot images).
    #[arg(long, value_name = "LOW,HIGH", default_value = "22,95")]
    pub band: String,
    /// Person band `LOW,HIGH` in °C: for 8-bit images through the calibration's grey→°C
    /// mapping (replaces --band), for radiometric images instead of the default person band.
    #[arg(long, value_name = "LOW,HIGH")]
    pub temperature_band: Option<String>,
    /// Automatic band for 8-bit images whose gain is unknown or automatic (AGC): chosen per
    /// frame from the thermal histogram (replaces --band and --temperature-band).
    #[arg(long, conflicts_with = "temperature_band")]
    pub auto_band: bool,
    /// Mask thermal images alone, in the thermal camera's own frame (SEQUENCE is then a folder
    /// of thermal images).
    #[arg(long)]
    pub thermal_only: bool,
    /// With --thermal-only and no calibration: kelvin per count of 16-bit images (FLIR
    /// TemperatureLinear: 0.01 or 0.1).
    #[arg(long, value_name = "K")]
    pub kelvin_per_count: Option<f64>,
    /// With --kelvin-per-count: kelvin of count 0.
    #[arg(long, value_name = "K", default_value_t = 0.0)]
    pub kelvin_offset: f64,
    /// Grey-value polarity of the thermal images.
    #[arg(long, value_enum, default_value_t = PolarityArg::Calibration)]
    pub polarity: PolarityArg,
    /// Bilateral filter diameter in pixels (0 = off).
    #[arg(long, default_value_t = 5)]
    pub bilateral: i32,
    /// Erosion kernel size, pixels.
    #[arg(long, default_value_t = 3)]
    pub erode: i32,
    /// Dilation kernel size after the erosion, pixels.
    #[arg(long, default_value_t = 3)]
    pub dilate: i32,
    /// Smallest person component, pixels.
    #[arg(long, default_value_t = 60)]
    pub min_area: usize,
    /// Dilation of the final person mask, pixels.
    #[arg(long, default_value_t = 2)]
    pub safety_margin: i32,
    /// Do not grow person masks along connected depth.
    #[arg(long)]
    pub no_grow: bool,
    /// Largest depth step when growing, metres (plus 3 % of the depth).
    #[arg(long, default_value_t = 0.06)]
    pub grow_step: f32,
    /// Reject warm components shorter than this many metres (after growing) that do not touch
    /// the image border (warm objects such as monitors and lamps).
    #[arg(long, value_name = "METRES")]
    pub min_person_height: Option<f32>,
    /// How SLAM treats pixels without thermal coverage.
    #[arg(long, value_enum, default_value_t = UnknownArg::Exclude)]
    pub unknown: UnknownArg,
    /// Mask only the first N frames.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Overwrite the files of a previous run in OUT.
    #[arg(long)]
    pub force: bool,
}

fn pair<T: std::str::FromStr + PartialOrd + Copy>(text: &str, flag: &str) -> Result<[T; 2]> {
    let v: Vec<T> = text
        .split(',')
        .map(|s| s.trim().parse::<T>().ok())
        .collect::<Option<_>>()
        .with_context(|| format!("{flag} `{text}`: expected `LOW,HIGH`"))?;
    match v[..] {
        [a, b] if a <= b => Ok([a, b]),
        _ => anyhow::bail!("{flag} `{text}`: expected two values LOW <= HIGH"),
    }
}

/// A band `LOW,HIGH` of real values with LOW < HIGH (°C bands).
fn strict_pair(text: &str, flag: &str) -> Result<[f64; 2]> {
    let [a, b] = pair::<f64>(text, flag)?;
    if !(a.is_finite() && b.is_finite() && a < b) {
        anyhow::bail!("{flag} `{text}`: LOW must be below HIGH");
    }
    Ok([a, b])
}

/// The band of a frame, for summaries.
pub fn band_text(band: &FrameBand) -> String {
    match band {
        FrameBand::Grey([a, b]) => format!("grey {a}-{b}"),
        FrameBand::Auto(Some(low)) => format!("auto hotness {low}-255"),
        FrameBand::Auto(None) => "auto: no people".to_string(),
        FrameBand::Celsius { band, background } => match background {
            Some(bg) => format!("{:.2}-{:.2} C (background {bg:.2} C)", band[0], band[1]),
            None => format!("{:.2}-{:.2} C", band[0], band[1]),
        },
    }
}

/// The mask settings of the arguments.
pub fn settings(args: &MaskArgs) -> Result<MaskSettings> {
    Ok(MaskSettings {
        bilateral_diameter: args.bilateral,
        grey_band: pair::<u8>(&args.band, "--band")?,
        temperature_band: args
            .temperature_band
            .as_deref()
            .map(|t| strict_pair(t, "--temperature-band"))
            .transpose()?,
        auto_band: args.auto_band.then(AutoBand::default),
        polarity: match args.polarity {
            PolarityArg::Calibration => None,
            PolarityArg::BlackHot => Some(ThermalPolarity::BlackHot),
            PolarityArg::WhiteHot => Some(ThermalPolarity::WhiteHot),
        },
        erode: args.erode,
        dilate: args.dilate,
        min_area: args.min_area,
        safety_margin: args.safety_margin,
        grow: (!args.no_grow).then_some(GrowSettings {
            depth_step: args.grow_step,
            ..GrowSettings::default()
        }),
        shape_check: args
            .min_person_height
            .map(|min_height| ShapeCheck { min_height }),
        unknown_policy: match args.unknown {
            UnknownArg::Static => UnknownPolicy::Static,
            UnknownArg::Exclude => UnknownPolicy::Exclude,
            UnknownArg::GeometricCheck => UnknownPolicy::GeometricCheck,
        },
        ..MaskSettings::default()
    })
}

/// Run `rdhslam mask`.
pub fn run(args: &MaskArgs, quiet: bool) -> Result<()> {
    if args.thermal_only {
        return crate::cli::mask_thermal::run(args, quiet);
    }
    let seq = Sequence::open(&args.sequence, &SequenceOptions::default())
        .with_context(|| format!("opening {}", args.sequence.display()))?;
    let rig = rig_of(&seq, args.calibration.as_deref())?;
    let s = settings(args)?;
    let mut registrar = Registrar::new(&rig, &RegisterOptions::default())?;
    let mut masker = Masker::new(&rig, &s)?;
    let radiometric = rig.has_radiometric_thermal();
    let mut counts = rdh_core::image::Image::new(0, 0, 1);
    prepare(&args.out, &["mask", "overlay"], args.force)?;
    let n = args.frames.unwrap_or(seq.len()).min(seq.len());
    let bar = progress_bar(n, quiet, "mask");
    let mut mask_list =
        String::from("# human masks in the depth frame: 255 person, 0 static, 128 unknown\n");
    let mut overlay_list =
        String::from("# overlays: persons red, unknown (no thermal) blue-dark\n");
    let mut summary =
        String::from("# timestamp covered_share person_pixels person_share components kept band\n");
    let mut frames = Vec::new();
    let (mut coverage, mut person_share) = (0.0, 0.0);
    for i in 0..n {
        let raw = seq.load(i).with_context(|| format!("loading frame {i}"))?;
        let (frame, m) = if radiometric {
            let frame = registrar.register_radiometric(&raw, &mut counts)?;
            let m = masker.compute_radiometric(&frame, &counts)?;
            (frame, m)
        } else {
            let frame = registrar.register(&raw)?;
            let m = masker.compute(&frame)?;
            (frame, m)
        };
        let name = format!("{:.6}.png", raw.timestamp);
        write_gray_png(&args.out.join("mask").join(&name), &m.mask)?;
        write_rgb_png(&args.out.join("overlay").join(&name), &overlay(&frame, &m))?;
        let _ = writeln!(mask_list, "{:.6} mask/{name}", raw.timestamp);
        let _ = writeln!(overlay_list, "{:.6} overlay/{name}", raw.timestamp);
        let share = m.person_pixels as f64 / m.mask.data.len().max(1) as f64;
        let kept = m.components.iter().filter(|c| c.kept).count();
        let _ = writeln!(
            summary,
            "{:.6} {:.4} {} {:.4} {} {kept} {}",
            raw.timestamp,
            m.covered_share,
            m.person_pixels,
            share,
            m.components.len(),
            band_text(&m.band)
        );
        coverage += m.covered_share;
        person_share += share;
        frames.push(serde_json::json!({
            "timestamp": raw.timestamp,
            "covered_share": m.covered_share,
            "person_pixels": m.person_pixels,
            "band": band_text(&m.band),
            "components": m.components.iter().map(|c| serde_json::json!({
                "area": c.area, "grown_area": c.grown_area, "height_m": c.height_m,
                "median_depth": c.median_depth, "touches_border": c.touches_border, "kept": c.kept,
            })).collect::<Vec<_>>(),
        }));
        bar.inc(1);
    }
    bar.finish();
    let nf = n.max(1) as f64;
    let _ = writeln!(
        summary,
        "# mean covered share {:.4}, mean person share {:.4}, unknown pixels: {:?}",
        coverage / nf,
        person_share / nf,
        s.unknown_policy
    );
    write_atomic(&args.out.join("mask.txt"), mask_list.as_bytes())?;
    write_atomic(&args.out.join("overlay.txt"), overlay_list.as_bytes())?;
    write_atomic(&args.out.join("summary.txt"), summary.as_bytes())?;
    let json = serde_json::json!({
        "sequence": args.sequence,
        "settings": format!("{s:?}"),
        "mean_covered_share": coverage / nf,
        "mean_person_share": person_share / nf,
        "frames": frames,
    });
    write_atomic(
        &args.out.join("mask.json"),
        (serde_json::to_string_pretty(&json)? + "\n").as_bytes(),
    )?;
    if !quiet {
        println!(
            "masked {n} frames into {}: thermal covers {:.1} % of the depth frame, people {:.1} %",
            args.out.display(),
            100.0 * coverage / nf,
            100.0 * person_share / nf
        );
    }
    Ok(())
}
