//! Rebuilding the dense map of a finished run with other parameters (`rdhslam map RUN`). The
//! run's sequence, rig file, mask source and settings come from its `run.json`, the surviving
//! keyframes and their final poses from `KeyFrameTrajectory.txt`. Each keyframe's frame is
//! prepared again exactly as during the run (registration, mask, resampling) and the map is
//! built by the same code, so the run's own parameters give the run's own map.

use super::{DenseMap, DenseMapper, DenseSettings};
use crate::pipeline::settings::RunSettings;
use crate::pipeline::{open_inputs, pinhole, MaskSource, Preparer, RunConfig};
use anyhow::{bail, Context, Result};
use rdh_core::trajectory_file::TrajectoryFormat;
use rdh_core::tum::read_tum;
use rdh_core::undistort::Undistorter;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// How a run was made, from its `run.json`; `dense` is left `None`.
pub fn run_config_of(run: &Path) -> Result<RunConfig> {
    let path = run.join("run.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("{}: cannot read the run record", path.display()))?;
    let json: Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a JSON run record", path.display()))?;
    let text_of = |key: &str| -> Result<String> {
        json[key]
            .as_str()
            .map(str::to_owned)
            .with_context(|| format!("{}: missing text key `{key}`", path.display()))
    };
    let mask = match text_of("mask")?.as_str() {
        "thermal" => MaskSource::Thermal,
        "none" => MaskSource::None,
        other => match other.strip_prefix("files:") {
            Some(dir) => MaskSource::Files(PathBuf::from(dir)),
            None => bail!("{}: key `mask` has unknown value `{other}`", path.display()),
        },
    };
    let settings = RunSettings::parse(&text_of("settings_yaml")?, &path)
        .with_context(|| format!("{}: key `settings_yaml`", path.display()))?;
    Ok(RunConfig {
        sequence: PathBuf::from(text_of("sequence")?),
        bag: bag_input_of(&json),
        calibration: Some(PathBuf::from(text_of("calibration")?)),
        associations: json["associations"].as_str().map(PathBuf::from),
        trajectory_format: TrajectoryFormat::Tum,
        settings,
        mask,
        deterministic: json["deterministic"].as_bool().unwrap_or(true),
        max_frames: None,
        preload: false,
        dense: None,
        map_files: Default::default(),
        feature_strip: 0,
        on_bad_frame: Default::default(),
        stop: None,
    })
}

/// The dense map of the run in `run` rebuilt with `dense`; `progress` is called after each
/// keyframe with (done, total).
pub fn rebuild_map(
    run: &Path,
    dense: &DenseSettings,
    mut progress: impl FnMut(usize, usize),
) -> Result<DenseMap> {
    let config = run_config_of(run)?;
    let kf_path = run.join("KeyFrameTrajectory.txt");
    let keyframes = read_tum(&kf_path).with_context(|| format!("reading {}", kf_path.display()))?;
    if keyframes.is_empty() {
        bail!("{}: the run has no keyframes", kf_path.display());
    }
    let inputs = open_inputs(&config)?;
    let stamps: Vec<f64> = (0..inputs.source.len())
        .filter_map(|i| inputs.source.timestamp(i))
        .collect();
    let mut preparer = Preparer::new(&config, inputs.source, &inputs.rig, &inputs.calibration)?;
    let undistorter = Undistorter::new(&inputs.rig.depth)?;
    let (w, h) = (inputs.rig.depth.width, inputs.rig.depth.height);
    let mut mapper = DenseMapper::new(dense.clone(), pinhole(&inputs.rig), w, h)?;
    for (k, kf) in keyframes.poses.iter().enumerate() {
        let index = stamps
            .iter()
            .position(|t| (t - kf.timestamp).abs() < 1e-4)
            .with_context(|| {
                format!(
                    "{}: keyframe {:.6} is not a frame of {}",
                    kf_path.display(),
                    kf.timestamp,
                    config.sequence.display()
                )
            })?;
        let frame = preparer.prepare(index)?;
        mapper
            .capture(
                kf.timestamp,
                frame.rdh(),
                frame.person_mask(),
                frame.tracker_depth(),
                &undistorter,
            )
            .with_context(|| format!("dense cloud of keyframe {:.6}", kf.timestamp))?;
        progress(k + 1, keyframes.len());
    }
    // The clouds are placed by the file's poses: a bad pose (a point too far out for the voxel
    // grid) is that file's fault.
    mapper.build(&keyframes).with_context(|| {
        format!(
            "building the dense map from the keyframe poses of {}",
            kf_path.display()
        )
    })
}

/// The bag topics a run used, from its `run.json` (`input_topics`); the defaults for runs of
/// folders.
fn bag_input_of(json: &Value) -> crate::pipeline::source::BagInput {
    let mut input = crate::pipeline::source::BagInput::default();
    let topics = &json["input_topics"];
    if let Some(t) = topics["rgb"].as_str() {
        input.topics.rgb = t.to_owned();
    }
    if let Some(t) = topics["depth"].as_str() {
        input.topics.depth = t.to_owned();
    }
    input.topics.thermal = topics["thermal"].as_str().map(str::to_owned);
    if let Some(k) = topics["thermal_kelvin_per_count"].as_f64() {
        input.thermal_kelvin_per_count = k;
    }
    input
}
