//! `rdhslam bench-length`: how the cost of a run grows with the sequence's length. The same
//! sequence is run on its first N frames for each requested N, each run a process of its own
//! (`rdhslam run --max-frames N --no-map`), so that its peak memory is its own. Per length the
//! table gives the wall and CPU time, the keyframes made and kept, the local bundle adjustments'
//! window sizes and time, the local-mapping time per frame early in the run (frames 100–199)
//! and over its last 100 frames, the peak resident memory and, when the sequence has
//! `groundtruth.txt`, the ATE. Written to `OUT/bench_length.md` and `OUT/bench_length.json`.

use anyhow::{bail, Context, Result};
use rdhslam::core::atomic::write_atomic;
use rdhslam::core::tum::read_tum;
use rdhslam::eval::{ape, AlignMode, ApeOptions};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Arguments of `rdhslam bench-length`.
#[derive(Debug, clap::Args)]
pub struct BenchLengthArgs {
    /// Sequence folder (any `rdhslam run` input).
    pub sequence: PathBuf,
    /// Output folder: one run folder per length and mode (OUT/<mode>_<N>), the table.
    pub out: PathBuf,
    /// Lengths in frames, comma-separated; each run uses the sequence's first N frames.
    #[arg(long, value_delimiter = ',', default_value = "250,500,1000")]
    pub lengths: Vec<usize>,
    /// Run modes, comma-separated: `deterministic` (local mapping synchronous) and/or
    /// `threaded` (local mapping and loop closing in their threads).
    #[arg(long, value_delimiter = ',', default_value = "deterministic,threaded")]
    pub modes: Vec<String>,
    /// Rig calibration file (default: SEQUENCE/calibration.yaml).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Settings file for every run (default: the built-in defaults).
    #[arg(long)]
    pub settings: Option<PathBuf>,
    /// Run without the thermal mask (sequences without thermal).
    #[arg(long)]
    pub no_thermal_mask: bool,
}

/// What one run measured.
#[derive(Clone, Debug, serde::Serialize)]
struct LengthFigures {
    mode: String,
    frames: usize,
    tracked: u64,
    wall_s: f64,
    cpu_s: Option<f64>,
    peak_rss_mb: Option<f64>,
    keyframes_created: u64,
    keyframes_in_map: u64,
    map_points: u64,
    ba_window_median: f64,
    ba_window_max: f64,
    ba_fixed_max: f64,
    ba_observations_max: f64,
    ba_ms_mean: f64,
    /// Mean local-mapping ms per frame over frames 100–199 (`None` for shorter runs).
    mapping_ms_early: Option<f64>,
    /// ... and over the run's last 100 frames.
    mapping_ms_last: f64,
    ate_rmse_m: Option<f64>,
}

/// Run the benchmark.
pub fn bench_length(args: &BenchLengthArgs) -> Result<()> {
    if args.lengths.is_empty() || args.lengths.contains(&0) {
        bail!("--lengths needs at least one length, each > 0");
    }
    for mode in &args.modes {
        if mode != "deterministic" && mode != "threaded" {
            bail!("--modes: unknown mode `{mode}` (deterministic or threaded)");
        }
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let exe = std::env::current_exe().context("cannot find the rdhslam executable")?;
    let mut rows = Vec::new();
    for mode in &args.modes {
        for &n in &args.lengths {
            let out = args.out.join(format!("{mode}_{n}"));
            eprintln!("bench-length: {mode}, {n} frames -> {}", out.display());
            let start = std::time::Instant::now();
            run_child(&exe, args, mode, n, &out)?;
            let wall = start.elapsed().as_secs_f64();
            rows.push(figures(args, mode, n, &out, wall)?);
        }
    }
    let table = markdown(&rows);
    println!("{table}");
    write_atomic(&args.out.join("bench_length.md"), table.as_bytes())?;
    let json = serde_json::to_string_pretty(&rows)?;
    write_atomic(&args.out.join("bench_length.json"), json.as_bytes())?;
    Ok(())
}

fn run_child(exe: &Path, args: &BenchLengthArgs, mode: &str, n: usize, out: &Path) -> Result<()> {
    let mut cmd = Command::new(exe);
    cmd.arg("run")
        .arg(&args.sequence)
        .arg(out)
        .args([
            "--max-frames",
            &n.to_string(),
            "--no-map",
            "--feature-strip",
            "0",
        ])
        .arg("--quiet");
    if mode == "deterministic" {
        cmd.arg("--deterministic");
    }
    if let Some(c) = &args.calibration {
        cmd.arg("--calibration").arg(c);
    }
    if let Some(s) = &args.settings {
        cmd.arg("--settings").arg(s);
    }
    if args.no_thermal_mask {
        cmd.arg("--no-thermal-mask");
    }
    let status = cmd
        .status()
        .with_context(|| format!("cannot start {}", exe.display()))?;
    if !status.success() {
        bail!("`rdhslam run` on {n} frames ({mode}) failed: {status}");
    }
    Ok(())
}

fn number(v: &Value, path: &[&str]) -> Option<f64> {
    path.iter().try_fold(v, |v, k| v.get(k))?.as_f64()
}

fn figures(
    args: &BenchLengthArgs,
    mode: &str,
    n: usize,
    out: &Path,
    wall_s: f64,
) -> Result<LengthFigures> {
    let path = out.join("run.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let run: Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let mapping: Vec<f64> = run["per_frame"]
        .as_array()
        .map(|frames| {
            frames
                .iter()
                .map(|f| number(f, &["slam", "ms_mapping"]).unwrap_or(0.0))
                .collect()
        })
        .unwrap_or_default();
    let mean = |s: &[f64]| {
        if s.is_empty() {
            0.0
        } else {
            s.iter().sum::<f64>() / s.len() as f64
        }
    };
    let frames = mapping.len();
    let early = (frames >= 200).then(|| mean(&mapping[100..200]));
    let last = mean(&mapping[frames.saturating_sub(100)..]);
    let cpu = match (
        number(&run, &["resources", "cpu_user_s"]),
        number(&run, &["resources", "cpu_system_s"]),
    ) {
        (Some(u), Some(s)) => Some(u + s),
        _ => None,
    };
    let gt_path = args.sequence.join("groundtruth.txt");
    let ate = if gt_path.is_file() {
        let gt = read_tum(&gt_path).with_context(|| format!("reading {}", gt_path.display()))?;
        let est_path = out.join("CameraTrajectory.txt");
        let est = read_tum(&est_path).with_context(|| format!("reading {}", est_path.display()))?;
        let options = ApeOptions {
            align: AlignMode::Se3,
            ..ApeOptions::default()
        };
        Some(
            ape(&gt, &est, &options)
                .with_context(|| format!("ATE of {}", out.display()))?
                .stats
                .rmse,
        )
    } else {
        None
    };
    let count = |k: &str| run[k].as_u64().unwrap_or(0);
    let ba = |k: &str, s: &str| number(&run, &["local_ba", k, s]).unwrap_or(0.0);
    Ok(LengthFigures {
        mode: mode.to_owned(),
        frames: n.min(frames.max(1)),
        tracked: count("tracked_frames"),
        wall_s,
        cpu_s: cpu,
        peak_rss_mb: number(&run, &["resources", "peak_rss_mb"]),
        keyframes_created: count("keyframes_created"),
        keyframes_in_map: count("keyframes_in_map"),
        map_points: count("map_points"),
        ba_window_median: ba("window", "median"),
        ba_window_max: ba("window", "max"),
        ba_fixed_max: ba("fixed", "max"),
        ba_observations_max: ba("observations", "max"),
        ba_ms_mean: ba("ms", "mean"),
        mapping_ms_early: early,
        mapping_ms_last: last,
        ate_rmse_m: ate,
    })
}

fn markdown(rows: &[LengthFigures]) -> String {
    let opt = |v: Option<f64>, scale: f64, digits: usize| {
        v.map_or_else(|| "–".to_owned(), |x| format!("{:.*}", digits, x * scale))
    };
    let mut s = String::from(
        "| mode | frames | tracked | wall [s] | CPU [s] | peak RSS [MB] | keyframes made | \
         keyframes kept | map points | BA window median / max | BA fixed max | BA obs max | \
         BA mean [ms] | mapping ms/frame 100–199 | mapping ms/frame last 100 | ATE [cm] |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {:.1} | {} | {} | {} | {} | {} | {:.0} / {:.0} | {:.0} | {:.0} | \
             {:.1} | {} | {:.1} | {} |\n",
            r.mode,
            r.frames,
            r.tracked,
            r.wall_s,
            opt(r.cpu_s, 1.0, 1),
            opt(r.peak_rss_mb, 1.0, 0),
            r.keyframes_created,
            r.keyframes_in_map,
            r.map_points,
            r.ba_window_median,
            r.ba_window_max,
            r.ba_fixed_max,
            r.ba_observations_max,
            r.ba_ms_mean,
            opt(r.mapping_ms_early, 1.0, 1),
            r.mapping_ms_last,
            opt(r.ate_rmse_m, 100.0, 2),
        ));
    }
    s
}
