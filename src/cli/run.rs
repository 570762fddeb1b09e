//! `rdhslam run SEQ OUT`: the full pipeline on a sequence folder or a recorded bag.

use super::progress::Progress;
use super::signals::Interrupted;
use anyhow::{bail, Context, Result};
use clap::Args;
use rdhslam::dense::{DenseSettings, Insertion};
use rdhslam::pipeline::settings::RunSettings;
use rdhslam::pipeline::{report, run as run_pipeline, MaskSource, RunConfig};
use rdhslam::pipeline::{BadFramePolicy, RunEnd, RunObserver, SkippedFrame};
use std::path::PathBuf;

/// Arguments of `rdhslam run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Sequence folder (rgb/, depth/, thermal/, the lists, calibration.yaml; see the README),
    /// or a recorded bag: a ROS 1 .bag, a ROS 2 .mcap or .db3, or a ROS 2 bag folder
    /// (metadata.yaml), read streaming (see the topic flags and docs/bags.md).
    pub sequence: PathBuf,
    /// Output folder: CameraTrajectory.txt, KeyFrameTrajectory.txt (TUM, camera-to-world),
    /// run.json (settings, tracking states, counts, per-stage timings), features.png (see
    /// --feature-strip) and the dense map:
    /// map.ply and map.pcd (filtered coloured cloud), map.ot (ColorOcTree) and map.bt (binary
    /// occupancy, as ROS octomap_server loads). Created if missing.
    pub out: PathBuf,
    /// Rig calibration file (default: SEQUENCE/calibration.yaml; required for a bag file).
    /// config/ has presets for the TUM RGB-D cameras: tum_fr1.yaml, tum_fr2.yaml, tum_fr3.yaml.
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
    /// Pair the colour and depth images as FILE lists them: the TUM RGB-D benchmark's
    /// `associate.py rgb.txt depth.txt` output, `t_rgb rgb/x.png t_depth depth/y.png` per line,
    /// paths relative to SEQUENCE (what ORB-SLAM2's RGB-D examples read). Default: rgb.txt and
    /// depth.txt paired by nearest time within 20 ms. Frame times are the depth times.
    #[arg(long, value_name = "FILE")]
    pub associations: Option<PathBuf>,
    /// Also write the trajectories in another format beside the TUM files (which are always
    /// written; eval, map and bench read them): `kitti` adds CameraTrajectory.kitti.txt (12
    /// numbers per line, row-major 3x4 camera-to-world [R|t]) and CameraTrajectory.kitti.times.txt
    /// (seconds, one per pose), `euroc` adds CameraTrajectory.euroc.csv (EuRoC ground-truth
    /// CSV, nanoseconds); likewise for KeyFrameTrajectory.
    #[arg(long, value_enum, default_value = "tum", value_name = "FORMAT")]
    pub trajectory_format: super::transform::FormatArg,
    /// Settings file (OpenCV FileStorage YAML, ORB-SLAM2 key names; every key required — start
    /// from config/settings.yaml or `--write-settings`). Default: the built-in defaults.
    #[arg(long, value_name = "FILE")]
    pub settings: Option<PathBuf>,
    /// Write the settings in use to FILE (a complete, commented settings file) and go on.
    #[arg(long, value_name = "FILE")]
    pub write_settings: Option<PathBuf>,
    /// Use every pixel, people included: the plain ORB-SLAM2-style baseline on the same data
    /// and the same code, with only the mask switched off. Needed for sequences without thermal.
    #[arg(long, conflicts_with = "mask_dir")]
    pub no_thermal_mask: bool,
    /// Read person masks from DIR/<depth image name>.png (255 = person) instead of computing
    /// them from the thermal image, e.g. a synthetic sequence's true mask/ folder.
    #[arg(long, value_name = "DIR")]
    pub mask_dir: Option<PathBuf>,
    /// Repeatable mode: local mapping runs synchronously, on each keyframe a fixed number of
    /// frames after it is made (settings key `LocalMapping.deterministicDelay`), and Ceres uses one
    /// thread, so the same input gives the same trajectory on every run. Without it local
    /// mapping runs in its own thread beside tracking (ORB-SLAM2's arrangement).
    #[arg(long)]
    pub deterministic: bool,
    /// Switch loop closing off (overrides the settings key `LoopClosing.enabled`): tracking and
    /// local mapping only, so the drift around a loop stays in the trajectory.
    #[arg(long)]
    pub no_loop_closing: bool,
    /// Use only the first N frames.
    #[arg(long, value_name = "N")]
    pub max_frames: Option<usize>,
    /// Read and prepare every frame before tracking starts (memory: about 2.5 MB per frame),
    /// so the per-stage timings in run.json measure the tracker alone rather than the tracker
    /// sharing the CPU with the frame reader; the trajectory is the same either way.
    #[arg(long)]
    pub preload: bool,
    /// Skip the dense map (no map.ply, map.pcd, map.ot, map.bt).
    #[arg(long)]
    pub no_map: bool,
    /// How the OctoMap is filled: `points` (the paper's: each filtered point a hit) or `rays`
    /// (each keyframe's points ray-cast from its camera centre, clearing free space).
    #[arg(long, value_enum, default_value = "points", value_name = "HOW")]
    pub map_insertion: MapInsertion,
    /// Grow the person mask by N pixels before removing people from the dense map: the pixels
    /// along a silhouette mix person and background depth and are often a pixel off in the
    /// thermal registration, so without a margin they leave a thin shell of the person in the map.
    #[arg(long, value_name = "N", default_value_t = 3)]
    pub mask_dilation: usize,
    /// Keep the dense map's points from unknown pixels (outside the thermal view) even where
    /// other keyframes see through them; by default they are dropped, which is what keeps
    /// people who walk outside the thermal view out of the map.
    #[arg(long)]
    pub no_free_space_check: bool,
    /// Save the final sparse map (keyframes, map points, covisibility) to FILE, a versioned
    /// binary file that --load-map reads.
    #[arg(long, value_name = "FILE")]
    pub save_map: Option<PathBuf>,
    /// Start from a map saved with --save-map: tracking relocalises in it (same camera and
    /// vocabulary required). Without --keep-mapping the map stays fixed and the tracker only
    /// localises (no keyframes, so add --no-map).
    #[arg(long, value_name = "FILE")]
    pub load_map: Option<PathBuf>,
    /// With --load-map: keep mapping (new keyframes and points) instead of only localising.
    #[arg(long, requires = "load_map")]
    pub keep_mapping: bool,
    /// Draw N frames spread over the run into features.png: the tracker's image with person
    /// pixels tinted, its tracked and unmatched keypoints, and the keypoints ORB finds on
    /// people without the mask (those the thermal mask rejected). 0 = no strip.
    #[arg(long, value_name = "N", default_value_t = 4)]
    pub feature_strip: usize,
    /// A frame whose files cannot be read or decoded (a truncated PNG, a missing image, a
    /// damaged bag message): `skip` leaves it out with a warning naming the file, as a dropped
    /// frame, and goes on; `stop` ends the run there and writes everything before it. Either
    /// way the frames left out are listed in run.json (`skipped_frames`); 25 bad frames in a row
    /// end the run (the input or its calibration is wrong, not damaged).
    #[arg(long, value_enum, default_value = "skip", value_name = "WHAT")]
    pub on_bad_frame: OnBadFrame,
    /// Record the run for the Rerun viewer into FILE (an .rrd, written when the run ends; open
    /// it with `rerun FILE`): per frame the pose, the tracker's pinhole, the registered colour,
    /// depth and thermal images, the person mask, the keypoints and the tracking state; per
    /// keyframe the keyframes and map points; at the end the trajectory, the ground truth (when
    /// the sequence has groundtruth.txt) and the dense cloud. See docs/viewer.md.
    #[arg(long, value_name = "FILE", conflicts_with = "rerun_connect")]
    pub rerun: Option<PathBuf>,
    /// Stream the same recording to a running Rerun viewer (start one with `rerun`); ADDR is
    /// its gRPC URL.
    #[arg(long, value_name = "ADDR", num_args = 0..=1,
          default_missing_value = VIEWER_ADDRESS)]
    pub rerun_connect: Option<String>,
    /// Topics of a bag input.
    #[command(flatten)]
    pub topics: super::bag::TopicArgs,
}

/// The address `--rerun-connect` takes without a value: the viewer's default.
const VIEWER_ADDRESS: &str = "rerun+http://127.0.0.1:9876/proxy";

/// `--on-bad-frame` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum OnBadFrame {
    /// Leave the frame out and go on.
    Skip,
    /// End the run at the frame, keeping what came before.
    Stop,
}

/// Where a run's progress and skipped-frame warnings go, and its recording when asked for.
struct Reporter {
    progress: Progress,
    /// Skipped frames warned about one by one; later ones are only counted.
    warned: usize,
    #[cfg(feature = "rerun")]
    recorder: Option<rdhslam::viewer::RunRecorder>,
}

/// Skipped frames named one by one; after that, run.json has them.
const SKIP_WARNINGS: usize = 10;

impl RunObserver for Reporter {
    fn frame_done(&mut self, done: usize, total: usize) {
        self.progress.set_length(total);
        self.progress.set_position(done);
    }

    fn frame_skipped(&mut self, frame: &SkippedFrame) {
        self.warned += 1;
        if self.warned <= SKIP_WARNINGS {
            self.progress.println(&format!(
                "rdhslam: warning: frame {} skipped: {}",
                frame.index, frame.error
            ));
        }
        if self.warned == SKIP_WARNINGS {
            self.progress
                .println("rdhslam: warning: further skipped frames are listed in run.json only");
        }
    }

    #[cfg(feature = "rerun")]
    fn run_started(&mut self, rig: &rdhslam::core::Rig) -> Result<()> {
        match &mut self.recorder {
            Some(r) => r.run_started(rig),
            None => Ok(()),
        }
    }

    #[cfg(feature = "rerun")]
    fn frame_tracked(&mut self, frame: &rdhslam::pipeline::TrackedFrame<'_>) -> Result<()> {
        match &mut self.recorder {
            Some(r) => r.frame_tracked(frame),
            None => Ok(()),
        }
    }
}

/// The recorder `--rerun` / `--rerun-connect` ask for.
#[cfg(feature = "rerun")]
fn recorder(args: &RunArgs) -> Result<Option<rdhslam::viewer::RunRecorder>> {
    use rdhslam::viewer::{RecordingSink, RunRecorder};
    let sink = match (&args.rerun, &args.rerun_connect) {
        (Some(file), _) => RecordingSink::File(file.clone()),
        (None, Some(address)) => RecordingSink::Viewer(address.clone()),
        (None, None) => return Ok(None),
    };
    Ok(Some(RunRecorder::new(&sink, &args.sequence)?))
}

#[cfg(not(feature = "rerun"))]
fn check_no_recording(args: &RunArgs) -> Result<()> {
    if args.rerun.is_some() || args.rerun_connect.is_some() {
        bail!(
            "this rdhslam was built without the `rerun` feature, so --rerun and \
             --rerun-connect are not available (build with `cargo build --release`)"
        );
    }
    Ok(())
}

/// `--map-insertion` values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MapInsertion {
    /// Each filtered point is a hit (no free space).
    Points,
    /// Ray casting from each keyframe's camera centre.
    Rays,
}

/// Run the subcommand.
pub fn run(args: &RunArgs, quiet: bool) -> Result<()> {
    let mut settings = match &args.settings {
        Some(path) => RunSettings::read(path)?,
        None => RunSettings::default(),
    };
    if args.no_loop_closing {
        settings.loop_closing = false;
    }
    if let Some(path) = &args.write_settings {
        rdhslam::core::atomic::write_atomic(path, settings.to_yaml().as_bytes())
            .with_context(|| format!("writing settings to {}", path.display()))?;
    }
    let mask = if args.no_thermal_mask {
        MaskSource::None
    } else if let Some(dir) = &args.mask_dir {
        MaskSource::Files(dir.clone())
    } else {
        MaskSource::Thermal
    };
    let config = RunConfig {
        sequence: args.sequence.clone(),
        bag: args.topics.bag_input(),
        calibration: args.calibration.clone(),
        associations: args.associations.clone(),
        trajectory_format: args.trajectory_format.format(),
        settings,
        mask,
        deterministic: args.deterministic,
        max_frames: args.max_frames,
        preload: args.preload,
        dense: (!args.no_map).then(|| DenseSettings {
            mask_dilation: args.mask_dilation,
            free_space_check: !args.no_free_space_check,
            insertion: match args.map_insertion {
                MapInsertion::Points => Insertion::Points,
                MapInsertion::Rays => Insertion::Rays,
            },
            ..DenseSettings::default()
        }),
        map_files: rdhslam::pipeline::map_files::MapFiles {
            load: args.load_map.clone(),
            keep_mapping: args.keep_mapping,
            save: args.save_map.clone(),
        },
        feature_strip: args.feature_strip,
        on_bad_frame: match args.on_bad_frame {
            OnBadFrame::Skip => BadFramePolicy::Skip,
            OnBadFrame::Stop => BadFramePolicy::Stop,
        },
        stop: Some(super::signals::install()?),
    };
    #[cfg(not(feature = "rerun"))]
    check_no_recording(args)?;
    let mut reporter = Reporter {
        progress: Progress::new("tracking", "frames", 0, quiet),
        warned: 0,
        #[cfg(feature = "rerun")]
        recorder: recorder(args)?,
    };
    let start = std::time::Instant::now();
    let mut output = run_pipeline(&config, &mut reporter)?;
    reporter.progress.finish();
    let wall = start.elapsed().as_secs_f64();
    report::write_outputs(&args.out, &config, &mut output, wall)?;
    #[cfg(feature = "rerun")]
    if let Some(recorder) = reporter.recorder.take() {
        if let Some(path) = recorder.finish(&output, &args.sequence)? {
            if !quiet {
                println!(
                    "wrote {} (open it with `rerun {}`)",
                    path.display(),
                    path.display()
                );
            }
        }
    }
    let warnings = report::warnings(&config, &output);
    if !output.camera_trajectory.is_empty() {
        for warning in &warnings {
            eprintln!("rdhslam: warning: {warning}");
        }
    }
    if let Some(d) = output.bag.as_ref().and_then(|b| b.damage.as_ref()) {
        eprintln!(
            "rdhslam: warning: {d}; the run used the {} frames before the damage",
            output.frames.len()
        );
    }
    if !quiet {
        let lost = output
            .frames
            .iter()
            .filter(|f| f.slam.state == rdhslam::slam::TrackingState::Lost)
            .count();
        let tracking: Vec<f64> = output.frames.iter().map(|f| f.slam.ms_tracking()).collect();
        let (median, mean) = report::median_mean(&tracking);
        println!(
            "{} frames, {} tracked, {lost} lost, {} keyframes; tracking {median:.1} ms median \
             ({mean:.1} mean); {wall:.1} s in all",
            output.frames.len(),
            output.camera_trajectory.len(),
            output.keyframe_trajectory.len(),
        );
        if let Some(b) = &output.bag {
            println!("{}", super::bag::pairing_summary(b));
        }
        if let Some(d) = &output.dense {
            let s = &d.stats;
            println!(
                "dense map: {} keyframes, {} -> {} (merged) -> {} points (voxel grid {}, \
                 statistical filter {}); {} occupied OctoMap leaves",
                s.keyframes_used,
                s.points_stitched,
                s.points_merged,
                s.points_map,
                s.points_voxel,
                s.points_statistical,
                s.octomap_occupied_leaves
            );
        }
        println!("wrote {}", args.out.display());
    }
    let kept = format!(
        "wrote the {} frames done of {} to {}",
        output.frames_done(),
        output.frames_total,
        args.out.display()
    );
    match &output.end {
        RunEnd::Interrupted {
            signal,
            final_steps_skipped,
        } => {
            return Err(Interrupted {
                signal: signal.unwrap_or(signal_hook::consts::SIGINT),
                kept: if *final_steps_skipped {
                    format!("{kept} (no dense map, no map file)")
                } else {
                    kept
                },
            }
            .into())
        }
        RunEnd::BadFrame { index, error } => {
            bail!("frame {index}: {error}; the run stopped there and {kept}")
        }
        RunEnd::Complete => {}
    }
    if output.camera_trajectory.is_empty() {
        bail!(
            "no frame was tracked ({kept}): {}",
            if warnings.is_empty() {
                "see run.json".to_owned()
            } else {
                warnings.join("; ")
            }
        );
    }
    Ok(())
}
