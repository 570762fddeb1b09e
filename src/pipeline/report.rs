//! The outputs of a run: `CameraTrajectory.txt` and `KeyFrameTrajectory.txt` (TUM,
//! camera-to-world, the names ORB-SLAM2 uses; with another trajectory format also
//! `*.kitti.txt` + `*.kitti.times.txt` or `*.euroc.csv` beside them) and `run.json` (settings, tracking states and
//! counts per frame, local-mapping counters, median and mean time per stage, and a `dense`
//! section: settings, points after each stage, file sizes, time per stage) and the dense map
//! (`map.ply`, `map.pcd`, `map.ot`, `map.bt`, see [`super::dense`]); for a bag, a `bag` section
//! (messages, frames, paired and unpaired messages per stream, damage) and the topics read
//! (`input_topics`). Each file is written to a
//! temporary name and renamed.

use super::{FrameRecord, RunConfig, RunEnd, RunOutput};
use crate::slam::{LoopEvent, TrackingMethod, TrackingState};
use anyhow::Result;
use rdh_core::atomic::write_atomic;
use rdh_core::trajectory_file::{write_trajectory, TrajectoryFormat};
use rdh_core::tum::write_tum;
use serde_json::{json, Value};
use std::path::Path;

/// Median and mean of a list of times, ms.
pub fn median_mean(values: &[f64]) -> (f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0);
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    (median, v.iter().sum::<f64>() / n as f64)
}

fn stage(frames: &[FrameRecord], f: impl Fn(&FrameRecord) -> f64) -> Value {
    let values: Vec<f64> = frames.iter().map(f).collect();
    let (median, mean) = median_mean(&values);
    json!({ "median_ms": median, "mean_ms": mean })
}

/// The local bundle adjustments: the largest and median window, fixed set and observations,
/// the mean time, and every adjustment.
fn local_ba_json(records: &[crate::slam::LocalBaRecord]) -> Value {
    let summary = |f: &dyn Fn(&crate::slam::LocalBaRecord) -> f64| {
        let values: Vec<f64> = records.iter().map(f).collect();
        let (median, mean) = median_mean(&values);
        let max = values.iter().copied().fold(0.0, f64::max);
        json!({ "median": median, "mean": mean, "max": max })
    };
    json!({
        "count": records.len(),
        "aborted": records.iter().filter(|r| r.aborted).count(),
        "discarded": records.iter().filter(|r| r.discarded).count(),
        "window": summary(&|r| f64::from(r.window)),
        "fixed": summary(&|r| f64::from(r.fixed)),
        "observations": summary(&|r| f64::from(r.observations)),
        "ms": summary(&|r| r.ms),
        "records": records,
    })
}

/// The run.json document.
pub fn run_json(config: &RunConfig, output: &RunOutput, wall_s: f64) -> Value {
    let frames = &output.frames;
    let count = |s: TrackingState| frames.iter().filter(|f| f.slam.state == s).count();
    let tracked: Vec<usize> = frames
        .iter()
        .filter(|f| f.slam.state == TrackingState::Ok)
        .map(|f| f.index)
        .collect();
    let lost: Vec<usize> = frames
        .iter()
        .filter(|f| f.slam.state == TrackingState::Lost)
        .map(|f| f.index)
        .collect();
    json!({
        "sequence": config.sequence.display().to_string(),
        "input_topics": output.bag.as_ref().map(|_| json!({
            "rgb": config.bag.topics.rgb,
            "depth": config.bag.topics.depth,
            "thermal": config.bag.topics.thermal,
            "thermal_kelvin_per_count": config.bag.thermal_kelvin_per_count,
        })),
        "bag": output.bag,
        "calibration": output.calibration.display().to_string(),
        "associations": config.associations.as_ref().map(|p| p.display().to_string()),
        "trajectory_format": config.trajectory_format.name(),
        "mask": match &config.mask {
            super::MaskSource::None => "none".to_owned(),
            super::MaskSource::Thermal => "thermal".to_owned(),
            super::MaskSource::Files(d) => format!("files:{}", d.display()),
        },
        "deterministic": config.deterministic,
        "settings_yaml": config.settings.to_yaml(),
        "end": output.end,
        "interrupted": matches!(output.end, RunEnd::Interrupted { .. }),
        "frames_total": output.frames_total,
        "frames_done": output.frames_done(),
        "on_bad_frame": config.on_bad_frame,
        "skipped_frames": output.skipped,
        "frames": frames.len(),
        "states": {
            "ok": count(TrackingState::Ok),
            "lost": count(TrackingState::Lost),
            "not_initialized": count(TrackingState::NotInitialized),
            "lost_frames": lost,
        },
        "tracked_frames": tracked.len(),
        "keyframes_created": frames.iter().filter(|f| f.slam.keyframe).count(),
        "keyframes_in_map": output.keyframe_trajectory.len(),
        "map_points": frames.last().map_or(0, |f| f.slam.n_map_points),
        "local_mapping": output.mapping,
        "local_ba": local_ba_json(&output.local_ba),
        "maps": maps_json(frames, &output.loop_events),
        "loop_closing": {
            "enabled": config.settings.loop_closing,
            "counters": output.loop_counters,
            "loops": output.loop_events,
        },
        "resources": super::resources::process_resources(),
        "timing": {
            "wall_s": wall_s,
            "load": stage(frames, |f| f.times.ms_load),
            "register": stage(frames, |f| f.times.ms_register),
            "mask": stage(frames, |f| f.times.ms_mask),
            "undistort": stage(frames, |f| f.times.ms_undistort),
            "orb_extract": stage(frames, |f| f.slam.ms_extract),
            "track_initial": stage(frames, |f| f.slam.ms_initial),
            "track_local_map": stage(frames, |f| f.slam.ms_local_map),
            "keyframe": stage(frames, |f| f.slam.ms_keyframe),
            "tracking": stage(frames, |f| f.slam.ms_tracking()),
            "local_mapping": stage(frames, |f| f.slam.ms_mapping),
            "slam_total": stage(frames, |f| f.slam.ms_total),
            "orb_extract_cpu": stage(frames, |f| f.slam.cpu_ms_extract),
            "tracking_cpu": stage(frames, |f| f.slam.cpu_ms_tracking()),
        },
        "dense": output.dense.as_ref().map(|d| json!({
            "settings": d.settings,
            "stats": d.stats,
        })),
        "per_frame": frames,
    })
}

/// What a user should hear about a run that produced little: never initialised (with the best
/// frame's depth-backed keypoints against the number needed), lost for a stretch of frames,
/// frames skipped. Empty for a run without trouble.
pub fn warnings(config: &RunConfig, output: &RunOutput) -> Vec<String> {
    let frames = &output.frames;
    let mut out = Vec::new();
    let initialised = frames
        .iter()
        .any(|f| f.slam.state != TrackingState::NotInitialized);
    if !frames.is_empty() && !initialised {
        let best = frames.iter().max_by_key(|f| f.slam.n_with_depth);
        if let Some(best) = best {
            out.push(format!(
                "tracking never initialised: the best of the {} frames (frame {}) had {} \
                 keypoints with depth, {} needed (Tracking.minInitPoints; depth range \
                 {}..{} m: is the depth all zero, or DepthMapFactor wrong?)",
                frames.len(),
                best.index,
                best.slam.n_with_depth,
                config.settings.min_init_points,
                config.settings.min_depth,
                config.settings.max_depth,
            ));
        }
    }
    let lost: Vec<usize> = frames
        .iter()
        .filter(|f| f.slam.state == TrackingState::Lost)
        .map(|f| f.index)
        .collect();
    if let (Some(first), Some(last)) = (lost.first(), lost.last()) {
        out.push(format!(
            "tracking was lost for {} of {} frames (between frame {first} and {last}); their \
             poses are missing from CameraTrajectory.txt (run.json: states.lost_frames)",
            lost.len(),
            frames.len()
        ));
    }
    let maps = MapCounts::of(frames, &output.loop_events);
    if maps.maps() > 1 {
        out.push(format!(
            "tracking started {} new map(s) after lost stretches (frames {:?}); {} of them are \
             still apart at the end, chained to the map before only by the motion model across \
             the gap (run.json: maps)",
            maps.new_map_frames.len(),
            maps.new_map_frames,
            maps.maps() - 1,
        ));
    }
    if !output.skipped.is_empty() {
        out.push(format!(
            "{} frames could not be read and were skipped (run.json: skipped_frames)",
            output.skipped.len()
        ));
    }
    out
}

/// Write the trajectories, the dense map (when built; its file sizes and write times go into
/// its stats) and run.json into `out` (created if needed).
pub fn write_outputs(
    out: &Path,
    config: &RunConfig,
    output: &mut RunOutput,
    wall_s: f64,
) -> Result<()> {
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("cannot create output folder {}: {e}", out.display()))?;
    // The TUM files are always written: `eval`, `map` and `bench` read them.
    for (name, trajectory) in [
        ("CameraTrajectory.txt", &output.camera_trajectory),
        ("KeyFrameTrajectory.txt", &output.keyframe_trajectory),
    ] {
        let tum = out.join(name);
        write_tum(&tum, trajectory)?;
        if config.trajectory_format != TrajectoryFormat::Tum {
            let path = config.trajectory_format.beside(&tum);
            write_trajectory(&path, trajectory, config.trajectory_format)?;
        }
    }
    if let Some(dense) = output.dense.as_mut() {
        crate::dense::write_map(out, dense)?;
    }
    super::feature_strip::write_strip(&out.join("features.png"), &output.strip)?;
    let text = serde_json::to_string_pretty(&run_json(config, output, wall_s))?;
    write_atomic(&out.join("run.json"), text.as_bytes())?;
    Ok(())
}

/// The maps of a run: the first, one per frame that started a new map after a lost stretch,
/// less those each loop joined to another and those a frame moved into an older map.
struct MapCounts {
    new_map_frames: Vec<usize>,
    rejoin_frames: Vec<usize>,
    maps_joined_by_loops: usize,
}

impl MapCounts {
    fn of(frames: &[FrameRecord], loops: &[LoopEvent]) -> Self {
        let frames_by = |method: TrackingMethod| -> Vec<usize> {
            frames
                .iter()
                .filter(|f| f.slam.method == method)
                .map(|f| f.index)
                .collect()
        };
        Self {
            new_map_frames: frames_by(TrackingMethod::NewMap),
            rejoin_frames: frames_by(TrackingMethod::RejoinedMap),
            maps_joined_by_loops: loops
                .iter()
                .map(|l| usize::try_from(l.maps_joined).unwrap_or(0))
                .sum(),
        }
    }

    fn merges(&self) -> usize {
        self.maps_joined_by_loops + self.rejoin_frames.len()
    }

    /// Maps at the end of the run.
    fn maps(&self) -> usize {
        (1 + self.new_map_frames.len()).saturating_sub(self.merges())
    }
}

fn maps_json(frames: &[FrameRecord], loops: &[LoopEvent]) -> Value {
    let m = MapCounts::of(frames, loops);
    json!({
        "new_map_frames": m.new_map_frames,
        "merges": m.merges(),
        "maps_at_end": m.maps(),
        "rejoin_frames": m.rejoin_frames,
        "merge_frames": loops
            .iter()
            .filter(|l| l.merged_maps)
            .map(|l| l.frame_index)
            .collect::<Vec<_>>(),
    })
}
