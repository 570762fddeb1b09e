//! `rdhslam settings defaults`: the default settings file.
//!
//! `rdhslam settings import`: an ORB-SLAM2 or ORB-SLAM3 RGB-D settings file (OpenCV FileStorage
//! YAML, e.g. ORB-SLAM2's `Examples/RGB-D/TUM1.yaml`) as rdhslam's two files: the rig
//! (`calibration.yaml`, one camera: ORB-SLAM's RGB-D input is depth registered to colour) and
//! the algorithm's settings (`settings.yaml`, the defaults with ORB-SLAM's values where rdhslam
//! has the same parameter).
//!
//! Both key sets are read: ORB-SLAM2's (and ORB-SLAM3's before its format 1.0) `Camera.fx`,
//! `ThDepth`, `DepthMapFactor`, `Camera.bf`; ORB-SLAM3's format 1.0 `Camera1.fx`,
//! `Stereo.ThDepth`, `RGBD.DepthMapFactor`, `Stereo.b` (baseline in metres, so bf = b x fx).
//! Every other key is reported as not converted.

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use opencv::prelude::*;
use rdh_core::fs_yaml::Reader;
use rdh_core::{Distortion, PinholeCamera, Pose, Rig};
use rdhslam::pipeline::settings::RunSettings;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Arguments of `rdhslam settings`.
#[derive(Debug, Args)]
pub struct SettingsArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: SettingsCommand,
}

/// `rdhslam settings` subcommands.
#[derive(Debug, Subcommand)]
pub enum SettingsCommand {
    /// Convert an ORB-SLAM2 / ORB-SLAM3 RGB-D settings file into OUT_DIR/calibration.yaml and
    /// OUT_DIR/settings.yaml, listing the keys it does not convert.
    Import(ImportArgs),
    /// Write the default settings file (every key with its default and a comment; the
    /// vocabulary path relative to the file's folder), to edit and pass to `--settings`.
    Defaults(DefaultsArgs),
}

/// Arguments of `rdhslam settings defaults`.
#[derive(Debug, Args)]
pub struct DefaultsArgs {
    /// The settings file to write.
    pub output: PathBuf,
    /// Replace the file when it exists.
    #[arg(long)]
    pub force: bool,
}

/// Arguments of `rdhslam settings import`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// ORB-SLAM2 or ORB-SLAM3 settings file (OpenCV FileStorage YAML, `%YAML:1.0`) of an RGB-D
    /// camera: Camera.fx/fy/cx/cy, Camera.k1/k2/p1/p2[/k3], DepthMapFactor, ... (ORB-SLAM3
    /// format 1.0: Camera1.fx, RGBD.DepthMapFactor, ...).
    pub input: PathBuf,
    /// Folder for calibration.yaml and settings.yaml (created if missing); pass them to
    /// `rdhslam run --calibration ... --settings ...`.
    pub out_dir: PathBuf,
    /// Image size as WxH when the file has no Camera.width / Camera.height (ORB-SLAM2's own
    /// files leave it out: ORB-SLAM2 takes it from the images), e.g. 640x480.
    #[arg(long, value_name = "WxH")]
    pub size: Option<String>,
    /// Replace calibration.yaml and settings.yaml when OUT_DIR already has them.
    #[arg(long)]
    pub force: bool,
}

/// Keys read but not needed: their meaning holds for rdhslam without a setting.
const NOT_NEEDED: &[(&str, &str)] = &[
    (
        "Camera.RGB",
        "rdhslam decodes every colour image to RGB itself",
    ),
    ("File.version", "the file's format, read to pick the keys"),
    ("Camera.type", "only PinHole is accepted"),
];

/// The settings file's values, read once.
struct Source<'a> {
    reader: Reader<'a>,
    used: BTreeSet<String>,
}

impl Source<'_> {
    /// The first of `keys` present as a number; `None` when none is present.
    fn number(&mut self, keys: &[&str]) -> Result<Option<f64>> {
        for key in keys {
            if let Some(node) = self.reader.node(key)? {
                self.used.insert((*key).to_owned());
                if !(node.is_real()? || node.is_int()?) {
                    return Err(self.reader.bad(key, "expected a number").into());
                }
                let v = node.to_f64()?;
                if !v.is_finite() {
                    return Err(self.reader.bad(key, "not finite").into());
                }
                return Ok(Some(v));
            }
        }
        Ok(None)
    }

    /// A whole number of `keys` in `min..=max`.
    fn whole(&mut self, keys: &[&str], min: f64, max: f64) -> Result<Option<i32>> {
        let Some(v) = self.number(keys)? else {
            return Ok(None);
        };
        if v.fract() != 0.0 || v < min || v > max {
            let key = keys
                .iter()
                .find(|k| self.used.contains(**k))
                .copied()
                .unwrap_or(keys[0]);
            return Err(self
                .reader
                .bad(
                    key,
                    format!("expected a whole number in {min}..{max}, got {v}"),
                )
                .into());
        }
        Ok(Some(v as i32))
    }

    /// A number of `keys` that must be above `min` when present.
    fn above(&mut self, keys: &[&str], min: f64) -> Result<Option<f64>> {
        let v = self.number(keys)?;
        if let Some(v) = v.filter(|v| *v <= min) {
            let key = keys.iter().find(|k| self.used.contains(**k)).copied();
            return Err(self
                .reader
                .bad(key.unwrap_or(keys[0]), format!("must be > {min}, got {v}"))
                .into());
        }
        Ok(v)
    }
}

fn parse_size(text: &str) -> Result<(usize, usize)> {
    let parsed = text
        .split_once(['x', 'X'])
        .and_then(|(w, h)| Some((w.trim().parse().ok()?, h.trim().parse().ok()?)))
        .filter(|(w, h): &(usize, usize)| *w > 0 && *h > 0);
    parsed.with_context(|| format!("--size `{text}`: expected WIDTHxHEIGHT, e.g. 640x480"))
}

/// The converted files' contents and the keys left out.
struct Converted {
    rig: Rig,
    settings: RunSettings,
    not_converted: Vec<String>,
    not_needed: Vec<(String, &'static str)>,
}

fn convert(args: &ImportArgs, text: &str) -> Result<Converted> {
    let path = args.input.as_path();
    let reader = Reader::open(text, path)?;
    let keys: Vec<String> = reader.fs.root(0)?.keys()?.to_vec();
    let mut s = Source {
        reader,
        used: BTreeSet::new(),
    };
    if let Some(node) = s.reader.node("Camera.type")? {
        let kind = if node.is_string()? {
            node.to_string()?
        } else {
            String::new()
        };
        if kind != "PinHole" {
            bail!(
                "{}: key `Camera.type`: {kind:?}: only pinhole cameras (PinHole) are supported",
                path.display()
            );
        }
    }
    let fx = s.above(&["Camera.fx", "Camera1.fx"], 0.0)?;
    let fy = s.above(&["Camera.fy", "Camera1.fy"], 0.0)?;
    let cx = s.number(&["Camera.cx", "Camera1.cx"])?;
    let cy = s.number(&["Camera.cy", "Camera1.cy"])?;
    let (Some(fx), Some(fy), Some(cx), Some(cy)) = (fx, fy, cx, cy) else {
        bail!(
            "{}: missing key `Camera.fx`, `Camera.fy`, `Camera.cx` or `Camera.cy` (ORB-SLAM3 \
             format 1.0: `Camera1.fx` ...): not an ORB-SLAM pinhole settings file",
            path.display()
        );
    };
    let mut d = [0.0; 5];
    for (slot, name) in d.iter_mut().zip(["k1", "k2", "p1", "p2", "k3"]) {
        let keys = [format!("Camera.{name}"), format!("Camera1.{name}")];
        *slot = s
            .number(&[keys[0].as_str(), keys[1].as_str()])?
            .unwrap_or(0.0);
    }
    let width = s.whole(&["Camera.width"], 1.0, 65535.0)?;
    let height = s.whole(&["Camera.height"], 1.0, 65535.0)?;
    let (width, height) = match (width, height, &args.size) {
        (_, _, Some(size)) => parse_size(size)?,
        (Some(w), Some(h), None) => (w as usize, h as usize),
        _ => bail!(
            "{}: missing key `Camera.width` or `Camera.height`: give the image size with --size \
             WxH (e.g. 640x480 for a Kinect)",
            path.display()
        ),
    };
    let depth_keys = ["DepthMapFactor", "RGBD.DepthMapFactor"];
    let depth_factor = s.above(&depth_keys, 0.0)?.with_context(|| {
        format!(
            "{}: missing key `DepthMapFactor` (ORB-SLAM3 format 1.0: `RGBD.DepthMapFactor`): \
             not an RGB-D settings file",
            path.display()
        )
    })?;
    let camera = PinholeCamera::new(width, height, [fx, fy, cx, cy], Distortion::from_array(d));
    let rig = Rig {
        depth: camera,
        depth_factor,
        rgb: camera,
        rgb_from_depth: Pose::identity(),
        thermal: None,
    };

    let mut settings = RunSettings::default();
    if let Some(bf) = s.above(&["Camera.bf"], 0.0)? {
        settings.bf = bf;
    } else if let Some(b) = s.above(&["Stereo.b"], 0.0)? {
        settings.bf = b * fx;
    }
    if let Some(th) = s.above(&["ThDepth", "Stereo.ThDepth"], 0.0)? {
        settings.th_depth = th;
    }
    if let Some(fps) = s.above(&["Camera.fps"], 0.0)? {
        // ORB-SLAM reads the rate into an integer frame count, as rdhslam's key is.
        settings.fps = (fps.round() as i32).max(1);
    }
    let orb = &mut settings.orb;
    if let Some(n) = s.whole(&["ORBextractor.nFeatures"], 1.0, 1e6)? {
        orb.n_features = n;
    }
    if let Some(f) = s.above(&["ORBextractor.scaleFactor"], 1.0)? {
        orb.scale_factor = f;
    }
    if let Some(n) = s.whole(&["ORBextractor.nLevels"], 1.0, 32.0)? {
        orb.n_levels = n;
    }
    if let Some(t) = s.whole(&["ORBextractor.iniThFAST"], 1.0, 255.0)? {
        orb.ini_fast_threshold = t;
    }
    if let Some(t) = s.whole(&["ORBextractor.minThFAST"], 1.0, 255.0)? {
        orb.min_fast_threshold = t;
    }
    let mut not_needed = Vec::new();
    let mut not_converted = Vec::new();
    for key in keys {
        if s.used.contains(&key) {
            continue;
        }
        match NOT_NEEDED.iter().find(|(k, _)| *k == key) {
            Some((_, why)) => not_needed.push((key, *why)),
            None => not_converted.push(key),
        }
    }
    Ok(Converted {
        rig,
        settings,
        not_converted,
        not_needed,
    })
}

/// Run `rdhslam settings`.
pub fn run(args: &SettingsArgs, quiet: bool) -> Result<()> {
    match &args.command {
        SettingsCommand::Import(a) => import(a, quiet),
        SettingsCommand::Defaults(a) => defaults(a, quiet),
    }
}

fn defaults(args: &DefaultsArgs, quiet: bool) -> Result<()> {
    if !args.force && args.output.exists() {
        bail!("{}: exists (--force replaces it)", args.output.display());
    }
    let yaml = RunSettings::default().to_yaml_for(&args.output);
    rdh_core::atomic::write_atomic(&args.output, yaml.as_bytes())?;
    if !quiet {
        println!("wrote {}", args.output.display());
    }
    Ok(())
}

fn import(args: &ImportArgs, quiet: bool) -> Result<()> {
    let text = std::fs::read_to_string(&args.input)
        .with_context(|| format!("cannot read settings file {}", args.input.display()))?;
    let converted = convert(args, &text)?;
    let calibration = args.out_dir.join("calibration.yaml");
    let settings_path = args.out_dir.join("settings.yaml");
    if !args.force {
        for p in [&calibration, &settings_path] {
            if p.exists() {
                bail!("{}: exists (--force replaces it)", p.display());
            }
        }
    }
    std::fs::create_dir_all(&args.out_dir)
        .with_context(|| format!("cannot create {}", args.out_dir.display()))?;
    let mut yaml = converted.settings.to_yaml();
    let note = provenance(&args.input, &converted.not_converted);
    yaml = yaml.replacen("---\n", &format!("---\n{note}"), 1);
    // What was written must be what `run --settings` accepts.
    RunSettings::parse(&yaml, &settings_path)
        .with_context(|| format!("{}: converted settings", args.input.display()))?;
    converted.rig.write(&calibration)?;
    rdh_core::atomic::write_atomic(&settings_path, yaml.as_bytes())?;
    if !converted.not_converted.is_empty() {
        eprintln!(
            "rdhslam: warning: {}: {} keys not converted (rdhslam has no such setting): {}",
            args.input.display(),
            converted.not_converted.len(),
            converted.not_converted.join(", ")
        );
    }
    if !quiet {
        for (key, why) in &converted.not_needed {
            println!("{key}: not needed ({why})");
        }
        println!(
            "wrote {} and {} (run with --calibration and --settings)",
            calibration.display(),
            settings_path.display()
        );
    }
    Ok(())
}

/// The comment at the top of the written settings file: where it came from, what was left out.
fn provenance(input: &Path, not_converted: &[String]) -> String {
    let mut note = format!(
        "# Imported from the ORB-SLAM settings file {} by `rdhslam settings import`.\n",
        input.display()
    );
    if !not_converted.is_empty() {
        note.push_str("# Not converted (no rdhslam setting):");
        for key in not_converted {
            note.push(' ');
            note.push_str(key);
        }
        note.push('\n');
    }
    note
}
