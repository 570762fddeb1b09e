//! `rdhslam run SEQ OUT`: the full pipeline on a sequence folder or a recorded bag.

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rdhslam::pipeline::dense::{DenseSettings, Insertion};
use rdhslam::pipeline::settings::RunSettings;
use rdhslam::pipeline::{report, run as run_pipeline, MaskSource, RunConfig};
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
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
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
    /// Repeatable mode: local mapping runs synchronously after each keyframe and Ceres uses one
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
    /// Topics of a bag input.
    #[command(flatten)]
    pub topics: super::bag::TopicArgs,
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
    };
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        let bar = ProgressBar::new(0);
        bar.set_style(
            ProgressStyle::with_template("tracking [{bar:40}] {pos}/{len} ({per_sec}, {eta} left)")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar
    };
    let start = std::time::Instant::now();
    let mut output = run_pipeline(&config, |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    report::write_outputs(&args.out, &config, &mut output, wall)?;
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
                "dense map: {} keyframes, {} -> {} (merged) -> {} (statistical) -> {} (voxel) \
                 points; {} occupied OctoMap leaves",
                s.keyframes_used,
                s.points_stitched,
                s.points_merged,
                s.points_statistical,
                s.points_voxel,
                s.octomap_occupied_leaves
            );
        }
        println!("wrote {}", args.out.display());
    }
    Ok(())
}
