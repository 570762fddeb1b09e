//! `rdhslam register`: resample each frame's colour and thermal images into the depth camera's
//! frame (RDH frames).

use super::progress::Progress;
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use rdh_core::atomic::write_atomic;
use rdh_core::image::DepthMmImage;
use rdh_core::sequence::{write_depth_png, write_gray_png, write_rgb_png};
use rdh_core::{Rig, Sequence, SequenceOptions};
use rdh_register::{RegisterOptions, Registrar, Sampling};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Sampling of the thermal image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
#[value(rename_all = "snake_case")]
pub enum SamplingArg {
    /// Bilinear interpolation.
    Bilinear,
    /// Nearest pixel (keeps the camera's grey values).
    Nearest,
}

/// Arguments of `rdhslam register`.
#[derive(Debug, Args)]
#[command(after_help = "\
Output: rgb/ (registered colour), rgb_valid/, thermal/, thermal_valid/ (8-bit PNG, 255 = valid),
depth/ (16-bit PNG, the input depth in the sequence's units), one list file per folder
(rgb.txt, ... : `timestamp path`, TUM style), calibration.yaml (the rig), register.json
(options and per-frame valid shares). Images are named by the depth timestamp.")]
pub struct RegisterArgs {
    /// The sequence folder (rgb/, depth/, thermal/, lists, calibration.yaml).
    pub sequence: PathBuf,
    /// Output folder (created; must not exist or be empty unless --force).
    pub out: PathBuf,
    /// Calibration file to use instead of SEQUENCE/calibration.yaml.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Thermal sampling.
    #[arg(long, value_enum, default_value_t = SamplingArg::Bilinear)]
    pub thermal_sampling: SamplingArg,
    /// Do not resolve occlusion (far surfaces may take the colour of near ones).
    #[arg(long)]
    pub no_occlusion: bool,
    /// Z-buffer tolerance, metres (plus --occlusion-tolerance-rel times the depth).
    #[arg(long, default_value_t = 0.03)]
    pub occlusion_tolerance: f32,
    /// Depth-proportional z-buffer tolerance, metres per metre.
    #[arg(long, default_value_t = 0.02)]
    pub occlusion_tolerance_rel: f32,
    /// Depths beyond this many metres count as no measurement.
    #[arg(long, default_value_t = 20.0)]
    pub max_depth: f32,
    /// Depth holes at most this many pixels wide take the colour and thermal value seen at
    /// the background depth that bounds them (their depth stays 0); 0 leaves them blank.
    #[arg(long, default_value_t = 0, value_name = "PIXELS")]
    pub hole_fill: usize,
    /// Largest timestamp difference when associating the streams, seconds.
    #[arg(long, default_value_t = 0.02)]
    pub max_time_diff: f64,
    /// Register only the first N frames.
    #[arg(long)]
    pub frames: Option<usize>,
    /// Overwrite the files of a previous run in OUT.
    #[arg(long)]
    pub force: bool,
}

/// Output folders of `rdhslam register`.
pub const DIRS: [&str; 5] = ["rgb", "rgb_valid", "thermal", "thermal_valid", "depth"];

/// Create `out` (empty, or `force`) with `dirs`.
pub fn prepare(out: &Path, dirs: &[&str], force: bool) -> Result<()> {
    if out.exists() {
        let non_empty = std::fs::read_dir(out)
            .with_context(|| format!("reading {}", out.display()))?
            .next()
            .is_some();
        if non_empty && !force {
            bail!(
                "{} exists and is not empty (pass --force to overwrite)",
                out.display()
            );
        }
    }
    for d in dirs {
        let p = out.join(d);
        std::fs::create_dir_all(&p).with_context(|| format!("creating {}", p.display()))?;
    }
    Ok(())
}

/// The rig of a sequence: `--calibration`, or the sequence's own.
pub fn rig_of(seq: &Sequence, calibration: Option<&Path>) -> Result<Rig> {
    match calibration {
        Some(p) => Rig::read(p).with_context(|| format!("reading {}", p.display())),
        None => seq.rig.with_context(|| {
            format!(
                "{} has no calibration.yaml; pass --calibration",
                seq.root.display()
            )
        }),
    }
}

/// Progress over `total` frames of `what`.
pub fn progress_bar(total: usize, quiet: bool, what: &str) -> Progress {
    Progress::new(what, "frames", total, quiet)
}

/// Run `rdhslam register`.
pub fn run(args: &RegisterArgs, quiet: bool) -> Result<()> {
    let seq = Sequence::open(
        &args.sequence,
        &SequenceOptions {
            max_time_diff: args.max_time_diff,
            ..SequenceOptions::default()
        },
    )
    .with_context(|| format!("opening {}", args.sequence.display()))?;
    let rig = rig_of(&seq, args.calibration.as_deref())?;
    let options = RegisterOptions {
        thermal_sampling: match args.thermal_sampling {
            SamplingArg::Bilinear => Sampling::Bilinear,
            SamplingArg::Nearest => Sampling::Nearest,
        },
        occlusion: !args.no_occlusion,
        occlusion_tolerance: args.occlusion_tolerance,
        occlusion_tolerance_rel: args.occlusion_tolerance_rel,
        max_depth: args.max_depth,
        hole_fill: args.hole_fill,
        ..RegisterOptions::default()
    };
    let mut registrar = Registrar::new(&rig, &options)?;
    prepare(&args.out, &DIRS, args.force)?;
    let n = args.frames.unwrap_or(seq.len()).min(seq.len());
    let bar = progress_bar(n, quiet, "register");
    let mut lists: Vec<String> = DIRS
        .iter()
        .map(|d| format!("# {d} (registered into the depth frame)\n"))
        .collect();
    let mut json_frames = Vec::new();
    let mut out = None;
    for i in 0..n {
        let raw = seq.load(i).with_context(|| format!("loading frame {i}"))?;
        let frame = match out.as_mut() {
            Some(f) => {
                registrar.register_into(&raw, f)?;
                f
            }
            None => out.insert(registrar.register(&raw)?),
        };
        let name = format!("{:.6}.png", raw.timestamp);
        let path = |d: &str| args.out.join(d).join(&name);
        write_rgb_png(&path("rgb"), &frame.rgb)?;
        write_gray_png(&path("rgb_valid"), &frame.rgb_valid)?;
        write_gray_png(&path("thermal"), &frame.thermal)?;
        write_gray_png(&path("thermal_valid"), &frame.thermal_valid)?;
        let depth = DepthMmImage {
            width: raw.depth.width,
            height: raw.depth.height,
            channels: 1,
            data: frame
                .depth
                .data
                .iter()
                .map(|z| (*z as f64 * rig.depth_factor).round().clamp(0.0, 65535.0) as u16)
                .collect(),
        };
        write_depth_png(&path("depth"), &depth)?;
        for (list, d) in lists.iter_mut().zip(DIRS) {
            let _ = writeln!(list, "{:.6} {d}/{name}", raw.timestamp);
        }
        let share = |v: &[u8]| v.iter().filter(|x| **x > 0).count() as f64 / v.len().max(1) as f64;
        json_frames.push(serde_json::json!({
            "timestamp": raw.timestamp,
            "rgb_valid_share": share(&frame.rgb_valid.data),
            "thermal_valid_share": share(&frame.thermal_valid.data),
        }));
        bar.inc(1);
    }
    bar.finish();
    for (list, d) in lists.iter().zip(DIRS) {
        write_atomic(&args.out.join(format!("{d}.txt")), list.as_bytes())?;
    }
    rig.write(&args.out.join("calibration.yaml"))?;
    let json = serde_json::json!({
        "sequence": args.sequence,
        "options": {
            "thermal_sampling": format!("{:?}", options.thermal_sampling),
            "occlusion": options.occlusion,
            "occlusion_tolerance": options.occlusion_tolerance,
            "occlusion_tolerance_rel": options.occlusion_tolerance_rel,
            "zbuffer_cell": options.zbuffer_cell,
            "max_depth": options.max_depth,
            "hole_fill": options.hole_fill,
        },
        "frames": json_frames,
    });
    write_atomic(
        &args.out.join("register.json"),
        (serde_json::to_string_pretty(&json)? + "\n").as_bytes(),
    )?;
    if !quiet {
        println!("registered {n} frames into {}", args.out.display());
    }
    Ok(())
}
