//! The `rdhslam` command line: one module per subcommand.

pub mod bag;
pub mod bench;
pub mod bench_length;
pub mod calibrate;
pub mod eval;
pub mod import;
pub mod map;
pub mod mask;
pub mod mask_thermal;
pub mod progress;
pub mod register;
pub mod run;
pub mod settings;
pub mod signals;
pub mod synth;
pub mod transform;
pub mod vocab;

use clap::{Parser, Subcommand};

/// rdhslam: visual SLAM for indoor scenes with moving people (RGB-D + thermal).
///
/// Trajectories are TUM files (`timestamp tx ty tz qx qy qz qw`, camera-to-world, metres);
/// `run --trajectory-format` and `transform` also write KITTI and EuRoC files.
/// Every output is written to a temporary name and renamed, so an interrupted run never leaves
/// a half-written file.
#[derive(Debug, Parser)]
#[command(name = "rdhslam", version, about, long_about)]
pub struct Cli {
    /// Print only errors.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// When stderr is not a terminal (a log file, a CI job), print a progress line every
    /// SECONDS instead of a progress bar.
    #[arg(long, global = true, value_name = "SECONDS", default_value_t = progress::DEFAULT_INTERVAL_S)]
    pub progress_interval: f64,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Evaluate trajectories: ATE and RPE against ground truth (evo's definitions), and the
    /// difference between two estimates of the same sequence (e.g. rdhslam vs plain ORB-SLAM2).
    Eval(eval::EvalArgs),
    /// Move every pose of a trajectory by one rigid transform of the world frame, and convert
    /// it between the TUM, KITTI and EuRoC formats.
    Transform(transform::TransformArgs),
    /// Render a synthetic RDH sequence (RGB, depth, thermal with exact ground truth: poses,
    /// person masks and geometry, registered renders) or a calibration set of the heated
    /// hollow chessboard.
    Synth(synth::SynthArgs),
    /// Calibrate the rig from chessboard views: intrinsics of the IR (= depth), RGB and thermal
    /// cameras, extrinsics depth->RGB and depth->thermal; writes calibration.yaml and a report.
    /// Also calibrates a stereo pair or any named cameras.
    Calibrate(calibrate::CalibrateArgs),
    /// Run the full pipeline on a sequence: registration, thermal person masks, tracking and
    /// local mapping on static features; writes CameraTrajectory.txt, KeyFrameTrajectory.txt
    /// and run.json.
    Run(run::RunArgs),
    /// Write a recorded ROS bag (ROS 1 .bag, ROS 2 .mcap/.db3 or bag folder) as a sequence
    /// folder, optionally with a calibration skeleton from its CameraInfo messages.
    Import(import::ImportArgs),
    /// Recorded ROS bags: list what one holds (`bag info`), or read and decode every frame
    /// without tracking (`bag frames`: counts, speed, peak memory).
    Bag(bag::BagArgs),
    /// Register each frame's RGB and thermal images into the depth camera's frame (RDH frames:
    /// registered colour, thermal, validity masks, depth).
    Register(register::RegisterArgs),
    /// Find the people in each frame's thermal image: person / static / unknown masks in the
    /// depth frame and overlay PNGs.
    Mask(mask::MaskArgs),
    /// Rebuild the dense map of a finished run with other parameters (stride, mask margin,
    /// filters, OctoMap resolution and insertion) from its keyframes' final poses.
    Map(map::MapArgs),
    /// The benchmark suite: synthetic presets over several seeds with and without the thermal
    /// mask (plus an optional real sequence); prints and writes a markdown table of ATE, RPE,
    /// tracked frames, the dense map's ghost share, tracking time and pipeline speed.
    Bench(bench::BenchArgs),
    /// How a run's cost grows with its length: the same sequence on its first N frames for
    /// several N, each in its own process; prints wall and CPU time, keyframes, local-BA window
    /// sizes, local-mapping time per frame early and late, peak memory and ATE per length.
    BenchLength(bench_length::BenchLengthArgs),
    /// Place-recognition vocabularies (DBoW2 text format, as ORB-SLAM2's ORBvoc.txt): train
    /// one from images, or describe one.
    Vocab(vocab::VocabArgs),
    /// Settings files: convert an ORB-SLAM2 / ORB-SLAM3 RGB-D settings file into rdhslam's
    /// calibration and settings files (`settings import`).
    Settings(settings::SettingsArgs),
}

/// OpenCV's own variable for the size of its thread pool (the ORB levels run on that pool).
const OPENCV_THREADS_VAR: &str = "OPENCV_FOR_THREADS_NUM";

/// Apply `OPENCV_FOR_THREADS_NUM` when it is set: Debian's OpenCV runs its pool on TBB, and
/// that backend does not read the variable itself.
fn apply_opencv_threads() -> anyhow::Result<()> {
    use anyhow::Context;
    let Ok(text) = std::env::var(OPENCV_THREADS_VAR) else {
        return Ok(());
    };
    let threads: i32 = text
        .trim()
        .parse()
        .ok()
        .filter(|n| *n >= 1)
        .with_context(|| {
            format!(
                "environment variable {OPENCV_THREADS_VAR}={text:?}: expected a thread count >= 1"
            )
        })?;
    opencv::core::set_num_threads(threads)
        .with_context(|| format!("setting OpenCV's pool to {threads} threads"))
}

/// Run the parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    apply_opencv_threads()?;
    progress::set_interval(cli.progress_interval)?;
    match cli.command {
        Command::Eval(args) => eval::run(&args, cli.quiet),
        Command::Transform(args) => transform::run(&args, cli.quiet),
        Command::Synth(args) => synth::run(&args, cli.quiet),
        Command::Calibrate(args) => calibrate::run(&args, cli.quiet),
        Command::Register(args) => register::run(&args, cli.quiet),
        Command::Mask(args) => mask::run(&args, cli.quiet),
        Command::Map(args) => map::run(&args, cli.quiet),
        Command::Run(args) => run::run(&args, cli.quiet),
        Command::Import(args) => import::run(&args, cli.quiet),
        Command::Bag(args) => bag::run(&args, cli.quiet),
        Command::Bench(args) => bench::run(&args, cli.quiet),
        Command::BenchLength(args) => bench_length::bench_length(&args),
        Command::Vocab(args) => vocab::run(&args, cli.quiet),
        Command::Settings(args) => settings::run(&args, cli.quiet),
    }
}
