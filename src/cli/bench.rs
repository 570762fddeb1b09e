//! `rdhslam bench`: the benchmark suite. Every synthetic preset is rendered for several seeds
//! and run with the thermal mask and without it (deterministic mode, no dense map during the
//! run, so the timing columns are the tracker's); a real sequence with ground truth can be added
//! (run without the mask: it has no thermal stream). After each synthetic run its dense map is
//! rebuilt from its keyframes (`rdhslam map` with the default settings, the map `rdhslam run`
//! makes) and its ghost share measured against the sequence's true bodies and static surface
//! ([`rdhslam::eval::person_points`]); `--no-ghosts` skips that. Prints a markdown table of medians over the
//! seeds and writes it with the per-run figures to `OUT/bench.md` and `OUT/bench.json`.

use super::progress::Progress;
use anyhow::{bail, Context, Result};
use rdh_synth::world::{Preset, RigChoice, SequenceConfig};
use rdhslam::core::atomic::write_atomic;
use rdhslam::core::tum::read_tum;
use rdhslam::dense::rebuild::rebuild_map;
use rdhslam::dense::DenseSettings;
use rdhslam::eval::person_points::truth_frame::{map_in_truth, slam_to_truth};
use rdhslam::eval::person_points::PersonPointReference;
use rdhslam::eval::{ape, rpe, AlignMode, ApeOptions, RpeOptions};
use rdhslam::pipeline::settings::RunSettings;
use rdhslam::pipeline::{report, run as run_pipeline, MaskSource, RunConfig};
use rdhslam::slam::TrackingState;
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::synth::RigArg;

/// Presets of the default suite (`loop` needs at least 1200 frames to close; add it with
/// `--presets loop --frames 1200`).
const DEFAULT_PRESETS: &str =
    "static,walking_xyz,walking_halfsphere,walking_rpy,sitting,warm_distractors";

/// Arguments of `rdhslam bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Folder for the rendered sequences (OUT/sequences), the runs (OUT/runs) and the table
    /// (OUT/bench.md, OUT/bench.json). Sequences already rendered there are reused.
    pub out: PathBuf,
    /// Synthetic presets, comma-separated (static, walking_xyz, walking_halfsphere,
    /// walking_rpy, sitting, loop, warm_distractors, crowded); empty = none.
    #[arg(long, value_delimiter = ',', default_value = DEFAULT_PRESETS)]
    pub presets: Vec<String>,
    /// Seeds of the synthetic sequences, comma-separated; the table shows medians over them.
    #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
    pub seeds: Vec<u64>,
    /// Frames per synthetic sequence (30 per second). The default keeps the whole suite
    /// (18 sequences, each run twice) near half an hour on 2 cores; `scripts/demo` runs 300.
    #[arg(long, default_value_t = 150)]
    pub frames: usize,
    /// Rig of the synthetic sequences.
    #[arg(long, value_enum, default_value_t = RigArg::Paper)]
    pub rig: RigArg,
    /// A real RGB-D sequence with groundtruth.txt (TUM layout), e.g. ../shared/data/7scenes-50;
    /// it has no thermal stream, so it runs without the mask.
    #[arg(long)]
    pub real: Option<PathBuf>,
    /// The real sequence's rig calibration (default: REAL/calibration.yaml).
    #[arg(long)]
    pub real_calibration: Option<PathBuf>,
    /// Algorithm settings file for every run (default: the built-in defaults,
    /// config/settings.yaml).
    #[arg(long)]
    pub settings: Option<PathBuf>,
    /// Read every frame into memory before tracking it (`rdhslam run --preload`): the tracking
    /// columns then time the tracker alone, as ORB-SLAM2's examples do, instead of the tracker
    /// sharing the CPU with the frame reader; pipeline FPS then includes the reading.
    #[arg(long)]
    pub preload: bool,
    /// Skip the ghost columns: no dense map is rebuilt after the synthetic runs and no ghost
    /// share measured (the dense map and the measurement add a few seconds per run; see
    /// `ms_dense_map` and `ms_ghosts` in OUT/bench.json).
    #[arg(long)]
    pub no_ghosts: bool,
}

/// The ghosts of one run's dense map.
#[derive(Clone, Debug, serde::Serialize)]
struct GhostFigures {
    /// Points of the dense map (after the voxel and statistical filters).
    points: usize,
    /// Share of them within 5 cm of a true body at any frame.
    near_body_share: f64,
    /// Share of them near a body and farther than 3 cm from the true static surface.
    ghost_share: f64,
    /// Rebuilding the dense map from the run's keyframes, ms.
    ms_dense_map: f64,
    /// Measuring its ghosts (the sequence's reference is read once per sequence), ms.
    ms_ghosts: f64,
}

/// What one run measured.
#[derive(Clone, Debug, serde::Serialize)]
struct RunFigures {
    ate_rmse_m: f64,
    rpe_rmse_m: f64,
    frames: usize,
    tracked: usize,
    tracking_median_ms: f64,
    tracking_mean_ms: f64,
    /// Thread CPU time of tracking: what the wall time would be on an idle machine.
    tracking_cpu_median_ms: f64,
    fps: f64,
    /// The dense map's ghosts (synthetic runs unless `--no-ghosts`).
    ghosts: Option<GhostFigures>,
}

/// One table row's runs: per seed, with and without the mask.
#[derive(Clone, Debug, serde::Serialize)]
struct Row {
    sequence: String,
    rig: String,
    seeds: Vec<u64>,
    masked: Vec<RunFigures>,
    unmasked: Vec<RunFigures>,
    /// Reading the true bodies and static surface of each seed's sequence, ms.
    ms_ghost_reference: Vec<f64>,
}

fn parse_presets(names: &[String]) -> Result<Vec<Preset>> {
    names
        .iter()
        .filter(|n| !n.trim().is_empty())
        .map(|n| {
            Preset::parse(n.trim()).with_context(|| {
                let all: Vec<&str> = Preset::ALL.iter().map(|p| p.name()).collect();
                format!(
                    "--presets: unknown preset `{n}` (known: {})",
                    all.join(", ")
                )
            })
        })
        .collect()
}

fn rig_choice(rig: RigArg) -> RigChoice {
    match rig {
        RigArg::Paper => RigChoice::Paper,
        RigArg::WideThermal => RigChoice::WideThermal,
    }
}

/// Render the sequence unless a complete one (synth.json is written last) is already there.
fn ensure_sequence(config: &SequenceConfig, dir: &Path, bar: &Progress) -> Result<()> {
    if dir.join("synth.json").is_file() && dir.join("groundtruth.txt").is_file() {
        return Ok(());
    }
    bar.set_message(format!("rendering {}", dir.display()));
    rdh_synth::write_sequence(config, dir, true, &|_| {})
        .with_context(|| format!("rendering {}", dir.display()))?;
    Ok(())
}

fn run_one(
    sequence: &Path,
    calibration: Option<&Path>,
    settings: &RunSettings,
    mask: MaskSource,
    preload: bool,
    ghosts: Option<&PersonPointReference>,
    out: &Path,
) -> Result<RunFigures> {
    let config = RunConfig {
        sequence: sequence.to_path_buf(),
        bag: Default::default(),
        calibration: calibration.map(Path::to_path_buf),
        associations: None,
        trajectory_format: rdhslam::core::trajectory_file::TrajectoryFormat::Tum,
        settings: settings.clone(),
        mask,
        deterministic: true,
        max_frames: None,
        preload,
        dense: None,
        map_files: Default::default(),
        feature_strip: 0,
        on_bad_frame: Default::default(),
        stop: None,
    };
    let start = Instant::now();
    let mut output = run_pipeline(&config, &mut |_, _| {})?;
    let wall = start.elapsed().as_secs_f64();
    report::write_outputs(out, &config, &mut output, wall)?;
    let gt_path = sequence.join("groundtruth.txt");
    let gt = read_tum(&gt_path).with_context(|| format!("reading {}", gt_path.display()))?;
    let est = &output.camera_trajectory;
    let ate = ape(
        &gt,
        est,
        &ApeOptions {
            align: AlignMode::Se3,
            ..ApeOptions::default()
        },
    )
    .with_context(|| format!("ATE of {}", out.display()))?;
    let rpe = rpe(&gt, est, &RpeOptions::default())
        .with_context(|| format!("RPE of {}", out.display()))?;
    let tracking: Vec<f64> = output.frames.iter().map(|f| f.slam.ms_tracking()).collect();
    let (median, mean) = report::median_mean(&tracking);
    let cpu: Vec<f64> = output
        .frames
        .iter()
        .map(|f| f.slam.cpu_ms_tracking())
        .collect();
    let (cpu_median, _) = report::median_mean(&cpu);
    let ghosts = ghosts
        .map(|reference| measure_ghosts(sequence, out, reference, &gt))
        .transpose()?;
    Ok(RunFigures {
        ate_rmse_m: ate.stats.rmse,
        rpe_rmse_m: rpe.stats.rmse,
        frames: output.frames.len(),
        tracked: output
            .frames
            .iter()
            .filter(|f| f.slam.state == TrackingState::Ok)
            .count(),
        tracking_median_ms: median,
        tracking_mean_ms: mean,
        tracking_cpu_median_ms: cpu_median,
        fps: output.frames.len() as f64 / wall.max(1e-9),
        ghosts,
    })
}

/// Rebuild the dense map of the run in `out` (default settings) and measure its ghosts.
fn measure_ghosts(
    sequence: &Path,
    out: &Path,
    reference: &PersonPointReference,
    gt: &rdhslam::core::Trajectory,
) -> Result<GhostFigures> {
    let start = Instant::now();
    let map = rebuild_map(out, &DenseSettings::default(), |_, _| {})
        .with_context(|| format!("dense map of the run {}", out.display()))?;
    let ms_dense_map = start.elapsed().as_secs_f64() * 1e3;
    let start = Instant::now();
    let kf_path = out.join("KeyFrameTrajectory.txt");
    let keyframes = read_tum(&kf_path).with_context(|| format!("reading {}", kf_path.display()))?;
    let align = slam_to_truth(gt, &keyframes).with_context(|| {
        format!(
            "placing the map of {} in the true world of {}",
            out.display(),
            sequence.display()
        )
    })?;
    let shares = reference.shares(&map_in_truth(&map.cloud.xyz, &align));
    Ok(GhostFigures {
        points: shares.points,
        near_body_share: shares.near_body,
        ghost_share: shares.ghosts,
        ms_dense_map,
        ms_ghosts: start.elapsed().as_secs_f64() * 1e3,
    })
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    Some(report::median_mean(&std::mem::take(&mut v)).0)
}

fn cell(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or_else(|| "–".to_owned(), |x| format!("{:.*}", digits, x * scale))
}

/// The markdown table: medians over seeds.
fn table(rows: &[Row]) -> String {
    let mut s = String::from(
        "| sequence | rig | seeds | frames | ATE masked [cm] | ATE unmasked [cm] | ratio | \
         RPE masked [cm/frame] | RPE unmasked [cm/frame] | tracked masked | tracked unmasked | \
         ghosts masked [%] | ghosts unmasked [%] | \
         tracking median [ms] | tracking CPU median [ms] | pipeline FPS |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let m =
            |f: fn(&RunFigures) -> f64, runs: &[RunFigures]| median(runs.iter().map(f).collect());
        let ate_m = m(|f| f.ate_rmse_m, &r.masked);
        let ate_u = m(|f| f.ate_rmse_m, &r.unmasked);
        let ratio = match (ate_m, ate_u) {
            (Some(a), Some(b)) if a > 0.0 => format!("{:.1}", b / a),
            _ => "–".to_owned(),
        };
        // Timing of the runs the product makes: masked when there is a mask.
        let timed = if r.masked.is_empty() {
            &r.unmasked
        } else {
            &r.masked
        };
        let frames = timed.first().map_or(0, |f| f.frames);
        let tracked = |runs: &[RunFigures]| {
            median(runs.iter().map(|f| f.tracked as f64).collect())
                .map_or_else(|| "–".to_owned(), |t| format!("{t:.0}/{frames}"))
        };
        // Ghost share: median over the runs that measured it ("–" when none did).
        let ghosts = |runs: &[RunFigures]| {
            median(
                runs.iter()
                    .filter_map(|f| f.ghosts.as_ref())
                    .filter(|g| g.points > 0)
                    .map(|g| g.ghost_share)
                    .collect(),
            )
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.sequence,
            r.rig,
            r.seeds.len().max(1),
            frames,
            cell(ate_m, 100.0, 2),
            cell(ate_u, 100.0, 2),
            ratio,
            cell(m(|f| f.rpe_rmse_m, &r.masked), 100.0, 3),
            cell(m(|f| f.rpe_rmse_m, &r.unmasked), 100.0, 3),
            tracked(&r.masked),
            tracked(&r.unmasked),
            cell(ghosts(&r.masked), 100.0, 2),
            cell(ghosts(&r.unmasked), 100.0, 2),
            cell(m(|f| f.tracking_median_ms, timed), 1.0, 1),
            cell(m(|f| f.tracking_cpu_median_ms, timed), 1.0, 1),
            cell(m(|f| f.fps, timed), 1.0, 1),
        ));
    }
    s
}

/// Run `rdhslam bench`.
pub fn run(args: &BenchArgs, quiet: bool) -> Result<()> {
    let presets = parse_presets(&args.presets)?;
    if presets.is_empty() && args.real.is_none() {
        bail!("nothing to run: give --presets or --real");
    }
    if !presets.is_empty() && args.seeds.is_empty() {
        bail!("--seeds: give at least one seed");
    }
    let settings = match &args.settings {
        Some(path) => RunSettings::read(path)?,
        None => RunSettings::default(),
    };
    let rig = rig_choice(args.rig);
    let runs_total = presets.len() * args.seeds.len() * 2 + usize::from(args.real.is_some());
    let bar = Progress::new("bench", "runs", runs_total, quiet);
    let mut rows = Vec::new();
    for &preset in &presets {
        let mut row = Row {
            sequence: preset.name().to_owned(),
            rig: rig.name().to_owned(),
            seeds: args.seeds.clone(),
            masked: Vec::new(),
            unmasked: Vec::new(),
            ms_ghost_reference: Vec::new(),
        };
        for &seed in &args.seeds {
            let name = format!(
                "{}_{}_seed{seed}_{}f",
                preset.name(),
                rig.name(),
                args.frames
            );
            let seq = args.out.join("sequences").join(&name);
            let config = SequenceConfig {
                preset,
                frames: args.frames,
                seed,
                rig,
                ..SequenceConfig::default()
            };
            ensure_sequence(&config, &seq, &bar)?;
            let reference = if args.no_ghosts {
                None
            } else {
                bar.set_message(format!("{name}: true bodies and static surface"));
                let start = Instant::now();
                let reference = PersonPointReference::read(&seq)
                    .with_context(|| format!("ghost reference of {}", seq.display()))?;
                row.ms_ghost_reference
                    .push(start.elapsed().as_secs_f64() * 1e3);
                Some(reference)
            };
            let runs = args.out.join("runs").join(&name);
            for (mask, dir, into) in [
                (MaskSource::Thermal, "masked", &mut row.masked),
                (MaskSource::None, "unmasked", &mut row.unmasked),
            ] {
                bar.set_message(format!("{name} {dir}"));
                into.push(run_one(
                    &seq,
                    None,
                    &settings,
                    mask,
                    args.preload,
                    reference.as_ref(),
                    &runs.join(dir),
                )?);
                bar.inc(1);
            }
        }
        rows.push(row);
    }
    if let Some(real) = &args.real {
        let name = real
            .file_name()
            .map_or_else(|| "real".to_owned(), |n| n.to_string_lossy().into_owned());
        bar.set_message(format!("{name} unmasked"));
        let figures = run_one(
            real,
            args.real_calibration.as_deref(),
            &settings,
            MaskSource::None,
            args.preload,
            None,
            &args.out.join("runs").join(&name).join("unmasked"),
        )?;
        bar.inc(1);
        rows.push(Row {
            sequence: name,
            rig: "real (no thermal)".to_owned(),
            seeds: Vec::new(),
            masked: Vec::new(),
            unmasked: vec![figures],
            ms_ghost_reference: Vec::new(),
        });
    }
    bar.finish();
    let table = table(&rows);
    let timing = if args.preload {
        "frames preloaded, so tracking ran alone (pipeline FPS includes the reading)"
    } else {
        "frames read beside tracking, so tracking shared the CPU with the reader"
    };
    let ghosts = if args.no_ghosts {
        "ghosts not measured (--no-ghosts)"
    } else {
        "ghosts = share of the dense map's points (rebuilt from the run's keyframes with the \
         default dense settings) within 5 cm of a true body at any frame and farther than 3 cm \
         from the true static surface (synthetic sequences only)"
    };
    let header = format!(
        "Deterministic runs, medians over seeds; ATE = RMSE after SE(3) alignment, RPE = RMSE \
         of the frame-to-frame translation error; tracking = per-frame time of the SLAM core \
         without local mapping; {timing}; {ghosts}.\n\n"
    );
    write_atomic(
        &args.out.join("bench.md"),
        format!("{header}{table}").as_bytes(),
    )?;
    write_atomic(
        &args.out.join("bench.json"),
        serde_json::to_string_pretty(&rows)?.as_bytes(),
    )?;
    if !quiet {
        print!("{table}");
        println!("wrote {}", args.out.join("bench.md").display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn figures(ghost_share: Option<f64>) -> RunFigures {
        RunFigures {
            ate_rmse_m: 0.01,
            rpe_rmse_m: 0.001,
            frames: 10,
            tracked: 10,
            tracking_median_ms: 20.0,
            tracking_mean_ms: 21.0,
            tracking_cpu_median_ms: 19.0,
            fps: 30.0,
            ghosts: ghost_share.map(|g| GhostFigures {
                points: 1000,
                near_body_share: g + 0.01,
                ghost_share: g,
                ms_dense_map: 1.0,
                ms_ghosts: 1.0,
            }),
        }
    }

    #[test]
    fn ghost_columns_are_medians_over_seeds_or_a_dash() {
        let rows = [
            Row {
                sequence: "walking_xyz".to_owned(),
                rig: "paper".to_owned(),
                seeds: vec![1, 2, 3],
                masked: [0.001, 0.004, 0.002].map(|g| figures(Some(g))).to_vec(),
                unmasked: [0.2, 0.1, 0.3].map(|g| figures(Some(g))).to_vec(),
                ms_ghost_reference: vec![1.0; 3],
            },
            Row {
                sequence: "real".to_owned(),
                rig: "real (no thermal)".to_owned(),
                seeds: Vec::new(),
                masked: Vec::new(),
                unmasked: vec![figures(None)],
                ms_ghost_reference: Vec::new(),
            },
        ];
        let t = table(&rows);
        let lines: Vec<&str> = t.lines().collect();
        let header: Vec<&str> = lines[0].split('|').map(str::trim).collect();
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
        let (gm, gu) = (col("ghosts masked [%]"), col("ghosts unmasked [%]"));
        assert_eq!(lines[1].matches("---").count(), header.len() - 2);
        let synth: Vec<&str> = lines[2].split('|').map(str::trim).collect();
        assert_eq!((synth[gm], synth[gu]), ("0.20", "20.00"));
        let real: Vec<&str> = lines[3].split('|').map(str::trim).collect();
        assert_eq!(real.len(), header.len());
        assert_eq!((real[gm], real[gu]), ("–", "–"));
    }
}
