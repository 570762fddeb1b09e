//! `rdhslam map RUN`: rebuild the dense map of a finished run with other parameters.

use super::progress::Progress;
use super::run::MapInsertion;
use anyhow::{Context, Result};
use clap::Args;
use rdhslam::core::atomic::write_atomic;
use rdhslam::dense::rebuild::rebuild_map;
use rdhslam::dense::{write_map, DenseSettings, Insertion};
use std::path::PathBuf;

/// Arguments of `rdhslam map`.
#[derive(Debug, Args)]
pub struct MapArgs {
    /// A folder written by `rdhslam run` (run.json, KeyFrameTrajectory.txt); its sequence and
    /// calibration must still be where run.json says.
    pub run: PathBuf,
    /// Output folder for map.ply, map.pcd, map.ot, map.bt and map.json (settings, points after
    /// each stage, times, file sizes). Default: RUN (its map files are replaced; run.json and
    /// the trajectories are left as they are).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Keep every N-th pixel along rows and columns.
    #[arg(long, value_name = "N", default_value_t = DenseSettings::default().stride)]
    pub stride: usize,
    /// Grow the person mask by N pixels before removing people.
    #[arg(long, value_name = "N", default_value_t = DenseSettings::default().mask_dilation)]
    pub mask_dilation: usize,
    /// Also remove the pixels the mask marks unknown (outside the thermal view).
    #[arg(long)]
    pub drop_unknown: bool,
    /// Keep the unknown pixels' points that other keyframes see through (by default they are
    /// dropped: outside the thermal view that is how a person who walked on is told from a
    /// wall).
    #[arg(long)]
    pub no_free_space_check: bool,
    /// Ignore depths beyond M metres.
    #[arg(long, value_name = "M", default_value_t = DenseSettings::default().max_depth)]
    pub max_depth: f64,
    /// Statistical outlier removal: neighbours per point.
    #[arg(long, value_name = "K", default_value_t = DenseSettings::default().outlier_k)]
    pub outlier_k: usize,
    /// Statistical outlier removal: standard-deviation multiplier.
    #[arg(long, value_name = "S", default_value_t = DenseSettings::default().outlier_stddev)]
    pub outlier_stddev: f64,
    /// Voxel filter leaf, metres.
    #[arg(long, value_name = "M", default_value_t = DenseSettings::default().voxel_leaf)]
    pub voxel_leaf: f64,
    /// OctoMap resolution, metres.
    #[arg(long, value_name = "M", default_value_t = DenseSettings::default().octomap_resolution)]
    pub octomap_resolution: f64,
    /// How the OctoMap is filled: `points` (each filtered point a hit) or `rays` (ray casting
    /// from each keyframe's camera centre, clearing free space).
    #[arg(long, value_enum, default_value = "points", value_name = "HOW")]
    pub map_insertion: MapInsertion,
}

/// Run the subcommand.
pub fn run(args: &MapArgs, quiet: bool) -> Result<()> {
    let settings = DenseSettings {
        stride: args.stride,
        mask_dilation: args.mask_dilation,
        drop_unknown: args.drop_unknown,
        free_space_check: !args.no_free_space_check,
        max_depth: args.max_depth,
        outlier_k: args.outlier_k,
        outlier_stddev: args.outlier_stddev,
        voxel_leaf: args.voxel_leaf,
        octomap_resolution: args.octomap_resolution,
        insertion: match args.map_insertion {
            MapInsertion::Points => Insertion::Points,
            MapInsertion::Rays => Insertion::Rays,
        },
    };
    let bar = Progress::new("dense map", "keyframes", 0, quiet);
    let start = std::time::Instant::now();
    let mut map = rebuild_map(&args.run, &settings, |done, total| {
        bar.set_length(total);
        bar.set_position(done);
    })?;
    bar.finish();
    let out = args.out.clone().unwrap_or_else(|| args.run.clone());
    std::fs::create_dir_all(&out)
        .with_context(|| format!("cannot create output folder {}", out.display()))?;
    write_map(&out, &mut map)?;
    let record = serde_json::json!({
        "run": args.run.display().to_string(),
        "settings": map.settings,
        "stats": map.stats,
        "wall_s": start.elapsed().as_secs_f64(),
    });
    write_atomic(
        &out.join("map.json"),
        serde_json::to_string_pretty(&record)?.as_bytes(),
    )?;
    if !quiet {
        println!(
            "{} keyframes, {} points after the filters; map.ply, map.pcd, map.ot, map.bt and \
             map.json in {} ({:.1} s)",
            map.stats.keyframes_used,
            map.stats.points_map,
            out.display(),
            start.elapsed().as_secs_f64()
        );
    }
    Ok(())
}
