//! `rdhslam eval`: ATE / RPE against ground truth, and the comparison of two estimates.

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use rdh_core::tum::read_tum;
use rdh_core::Trajectory;
use rdh_eval::{
    ape, compare_trajectories, rpe, AlignMode, ApeOptions, ApeResult, AssociationOptions,
    CompareOptions, Comparison, Delta, RpeOptions, RpeResult,
};
use rdhslam::plot::{write_trajectory_plot, ErrorSeries, PathSeries};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Unit of the RPE delta.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
pub enum DeltaUnit {
    /// Pose pairs `delta` frames apart (evo's default).
    Frames,
    /// Pose pairs `delta` metres of path apart (evo's `--delta_unit m`); also reports drift per metre.
    M,
}

/// Arguments of `rdhslam eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Ground-truth trajectory (TUM), e.g. a sequence's groundtruth.txt.
    #[arg(long, value_name = "GT")]
    pub gt: PathBuf,
    /// Estimated trajectory (TUM), e.g. rdhslam's CameraTrajectory.txt.
    #[arg(long, value_name = "EST")]
    pub est: PathBuf,
    /// A second estimate of the same sequence (TUM), e.g. plain ORB-SLAM2's
    /// CameraTrajectory.txt: evaluated like EST, and compared with EST (max and RMS position
    /// difference, the paper's comparison).
    #[arg(long, value_name = "OTHER")]
    pub compare: Option<PathBuf>,
    /// Align each estimate onto the ground truth with Umeyama's method, SE(3) (evo's `-a`).
    /// The comparison then aligns OTHER onto EST too.
    #[arg(short = 'a', long)]
    pub align: bool,
    /// Correct the scale too: Sim(3) with `-a`, scale only without (evo's `-s`).
    #[arg(short = 's', long)]
    pub correct_scale: bool,
    /// Largest timestamp difference for associating poses, seconds (evo's `--t_max_diff`).
    #[arg(long, default_value_t = rdh_eval::associate::DEFAULT_MAX_DIFF, value_name = "S")]
    pub max_diff: f64,
    /// Seconds added to the estimates' timestamps before association (evo's `--t_offset`).
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    pub t_offset: f64,
    /// RPE: distance between the poses of a pair, in `--delta-unit`s (evo's `--delta`).
    #[arg(long, default_value_t = 1.0, value_name = "N")]
    pub delta: f64,
    /// RPE: unit of `--delta`.
    #[arg(long, value_enum, default_value_t = DeltaUnit::Frames)]
    pub delta_unit: DeltaUnit,
    /// Folder for eval.json and eval.png (created if needed; default: EST's folder).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Do not draw eval.png.
    #[arg(long)]
    pub no_plot: bool,
}

/// The evaluation of one estimate against ground truth.
#[derive(Debug, Serialize)]
pub struct EstimateReport {
    /// The estimate's file.
    pub path: PathBuf,
    /// Absolute trajectory error (translation part).
    pub ape: ApeResult,
    /// Relative pose error (translation part).
    pub rpe: RpeResult,
}

/// Everything `eval` computes, as written to eval.json.
#[derive(Debug, Serialize)]
pub struct EvalReport {
    /// The ground-truth file.
    pub ground_truth: PathBuf,
    /// EST against ground truth.
    pub estimate: EstimateReport,
    /// OTHER against ground truth, with `--compare`.
    pub other: Option<EstimateReport>,
    /// EST versus OTHER, with `--compare`.
    pub difference: Option<Comparison>,
}

impl EvalArgs {
    fn align_mode(&self) -> AlignMode {
        match (self.align, self.correct_scale) {
            (false, false) => AlignMode::None,
            (true, false) => AlignMode::Se3,
            (true, true) => AlignMode::Sim3,
            (false, true) => AlignMode::ScaleOnly,
        }
    }

    fn association(&self) -> AssociationOptions {
        AssociationOptions {
            max_diff: self.max_diff,
            offset_2: self.t_offset,
        }
    }

    fn delta(&self) -> Result<Delta> {
        anyhow::ensure!(
            self.delta.is_finite() && self.delta > 0.0,
            "--delta {} must be positive",
            self.delta
        );
        Ok(match self.delta_unit {
            DeltaUnit::Frames => {
                anyhow::ensure!(
                    self.delta.fract() == 0.0,
                    "--delta {} must be a whole number of frames",
                    self.delta
                );
                Delta::Frames(self.delta as usize)
            }
            DeltaUnit::M => Delta::Metres(self.delta),
        })
    }
}

fn evaluate(args: &EvalArgs, gt: &Trajectory, path: &Path) -> Result<(Trajectory, EstimateReport)> {
    let est = read_tum(path)?;
    let ape_result = ape(
        gt,
        &est,
        &ApeOptions {
            association: args.association(),
            align: args.align_mode(),
        },
    )
    .with_context(|| format!("ATE of {} against {}", path.display(), args.gt.display()))?;
    let rpe_result = rpe(
        gt,
        &est,
        &RpeOptions {
            association: args.association(),
            align: args.align_mode(),
            delta: args.delta()?,
            ..RpeOptions::default()
        },
    )
    .with_context(|| format!("RPE of {} against {}", path.display(), args.gt.display()))?;
    Ok((
        est,
        EstimateReport {
            path: path.to_path_buf(),
            ape: ape_result,
            rpe: rpe_result,
        },
    ))
}

/// The file name with its folder (`masked/CameraTrajectory.txt`): runs name their trajectories
/// alike, so the folder is what tells them apart in tables and legends.
fn file_name(path: &Path) -> String {
    let Some(name) = path.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return path.display().to_string();
    };
    match path
        .parent()
        .and_then(Path::file_name)
        .map(|d| d.to_string_lossy().into_owned())
    {
        Some(dir) if !dir.is_empty() => format!("{dir}/{name}"),
        _ => name,
    }
}

/// The table `eval` prints.
pub fn format_table(report: &EvalReport) -> String {
    let mut lines = vec![format!(
        "{:<28} {:>6} {:>8} {:>12} {:>10} {:>10} {:>10} {:>12}",
        "trajectory", "poses", "matched", "ATE rmse[m]", "mean", "median", "max", "RPE rmse[m]"
    )];
    for r in std::iter::once(&report.estimate).chain(report.other.as_ref()) {
        let s = &r.ape.stats;
        lines.push(format!(
            "{:<28} {:>6} {:>8} {:>12.6} {:>10.6} {:>10.6} {:>10.6} {:>12.6}",
            file_name(&r.path),
            r.ape.num_estimate_poses,
            r.ape.num_associated,
            s.rmse,
            s.mean,
            s.median,
            s.max,
            r.rpe.stats.rmse
        ));
    }
    if let (Some(d), Some(other)) = (&report.difference, &report.other) {
        lines.push(format!(
            "difference {} vs {}: max {:.6} m, RMS {:.6} m, mean {:.6} m over {} poses ({:.3} m of path)",
            file_name(&report.estimate.path),
            file_name(&other.path),
            d.max,
            d.rms,
            d.mean,
            d.num_associated,
            d.first_path_length
        ));
    }
    lines.join("\n")
}

/// Run `rdhslam eval`.
pub fn run(args: &EvalArgs, quiet: bool) -> Result<()> {
    let gt = read_tum(&args.gt)?;
    let (_, estimate) = evaluate(args, &gt, &args.est)?;
    let (other, difference) = match &args.compare {
        Some(path) => {
            let (other_traj, other) = evaluate(args, &gt, path)?;
            let est = read_tum(&args.est)?;
            let difference = compare_trajectories(
                &est,
                &other_traj,
                &CompareOptions {
                    association: AssociationOptions {
                        max_diff: args.max_diff,
                        offset_2: 0.0,
                    },
                    align: args.align_mode(),
                },
            )
            .with_context(|| format!("comparing {} with {}", args.est.display(), path.display()))?;
            (Some(other), Some(difference))
        }
        None => (None, None),
    };
    let report = EvalReport {
        ground_truth: args.gt.clone(),
        estimate,
        other,
        difference,
    };

    let out = match &args.out {
        Some(dir) => dir.clone(),
        None => args
            .est
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from(".")),
    };
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let json_path = out.join("eval.json");
    let json = serde_json::to_string_pretty(&report)?;
    rdh_core::atomic::write_atomic(&json_path, json.as_bytes())?;
    let plot_path = out.join("eval.png");
    if !args.no_plot {
        write_plot(&plot_path, &report)?;
    }
    if !quiet {
        println!("{}", format_table(&report));
        println!("wrote {}", json_path.display());
        if !args.no_plot {
            println!("wrote {}", plot_path.display());
        }
    }
    Ok(())
}

fn write_plot(path: &Path, report: &EvalReport) -> Result<()> {
    let estimates: Vec<&EstimateReport> = std::iter::once(&report.estimate)
        .chain(report.other.as_ref())
        .collect();
    let names: Vec<String> = estimates.iter().map(|r| file_name(&r.path)).collect();
    let mut paths = vec![PathSeries {
        label: "ground truth",
        positions: report.estimate.ape.reference.positions(),
    }];
    let mut errors = Vec::new();
    let t0 = report
        .estimate
        .ape
        .errors
        .first()
        .map(|e| e.reference_timestamp)
        .unwrap_or(0.0);
    for (r, name) in estimates.iter().zip(&names) {
        paths.push(PathSeries {
            label: name,
            positions: r.ape.aligned_estimate.positions(),
        });
        errors.push(ErrorSeries {
            label: name,
            samples: r
                .ape
                .errors
                .iter()
                .map(|e| (e.reference_timestamp - t0, e.error))
                .collect(),
        });
    }
    let title = format!(
        "ATE {} ({})",
        names.join(" / "),
        match report.estimate.ape.align {
            AlignMode::None => "not aligned",
            AlignMode::Se3 => "SE(3)-aligned",
            AlignMode::Sim3 => "Sim(3)-aligned",
            AlignMode::ScaleOnly => "scale-corrected",
            AlignMode::Origin => "origin-aligned",
        }
    );
    write_trajectory_plot(path, &title, &paths, &errors)
}
