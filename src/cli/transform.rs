//! `rdhslam transform`: change the world frame of a trajectory, and convert it between the
//! TUM, KITTI and EuRoC formats.

use anyhow::{bail, Context, Result};
use clap::Args;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rdh_core::kitti::{times_path, KittiTimes};
use rdh_core::trajectory_file::TrajectoryFormat;
use rdh_core::trajectory_file::{detect_format, read_trajectory, write_trajectory};
use std::path::{Path, PathBuf};

/// A trajectory format on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatArg {
    /// TUM: `timestamp tx ty tz qx qy qz qw` per line (seconds, metres).
    Tum,
    /// KITTI odometry: 12 numbers per line, the row-major 3x4 camera-to-world [R|t], no
    /// timestamps; the times are a separate file, one time in seconds per line.
    Kitti,
    /// EuRoC ground-truth CSV: `#timestamp [ns],p_x,p_y,p_z [m],q_w,q_x,q_y,q_z`.
    Euroc,
}

impl FormatArg {
    /// The format in the core crate's terms.
    pub fn format(self) -> TrajectoryFormat {
        match self {
            FormatArg::Tum => TrajectoryFormat::Tum,
            FormatArg::Kitti => TrajectoryFormat::Kitti,
            FormatArg::Euroc => TrajectoryFormat::Euroc,
        }
    }
}

/// Arguments of `rdhslam transform`.
#[derive(Debug, Args)]
pub struct TransformArgs {
    /// Input trajectory: TUM, KITTI or EuRoC (see --from).
    pub input: PathBuf,
    /// Output trajectory in the --to format, written atomically (KITTI: and its times file,
    /// OUTPUT's name with `.times.txt` for its extension).
    pub output: PathBuf,
    /// Format of INPUT. Default: told from its name (`.csv`: euroc; `.kitti`, `.kitti.txt`:
    /// kitti), else from its first pose line (12 numbers: kitti; 8: tum; commas: euroc).
    #[arg(long, value_enum, value_name = "FORMAT")]
    pub from: Option<FormatArg>,
    /// Format of OUTPUT. Default: told from its name as for --from, else tum.
    #[arg(long, value_enum, value_name = "FORMAT")]
    pub to: Option<FormatArg>,
    /// Times of a KITTI input, one time in seconds per line and pose (KITTI odometry's
    /// times.txt). Default: INPUT's name with `.times.txt` for its extension when that file
    /// exists (what rdhslam writes), else --rate.
    #[arg(long, value_name = "FILE", conflicts_with = "rate")]
    pub times: Option<PathBuf>,
    /// Poses per second of a KITTI input without a times file: pose i is at i / HZ seconds.
    /// Without it or --times (and no times file beside INPUT), pose i is at i seconds.
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// Translation of the transform, metres, as `x,y,z`.
    #[arg(
        long,
        value_name = "X,Y,Z",
        default_value = "0,0,0",
        allow_hyphen_values = true
    )]
    pub translation: String,
    /// Rotation of the transform as roll, pitch, yaw in degrees (about x, then y, then z:
    /// R = Rz(yaw) Ry(pitch) Rx(roll)), as `roll,pitch,yaw`.
    #[arg(
        long,
        value_name = "R,P,Y",
        default_value = "0,0,0",
        allow_hyphen_values = true
    )]
    pub rotation_deg: String,
    /// Seconds added to every timestamp.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub time_offset: f64,
}

fn triple(text: &str, flag: &str) -> Result<Vector3<f64>> {
    let values: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .with_context(|| format!("{flag} `{text}`: expected three numbers `a,b,c`"))?;
    if values.len() != 3 || values.iter().any(|v| !v.is_finite()) {
        bail!("{flag} `{text}`: expected three finite numbers `a,b,c`");
    }
    Ok(Vector3::new(values[0], values[1], values[2]))
}

/// The transform `new_world_from_world` the arguments describe.
pub fn transform_of(args: &TransformArgs) -> Result<Isometry3<f64>> {
    let t = triple(&args.translation, "--translation")?;
    let r = triple(&args.rotation_deg, "--rotation-deg")?.map(f64::to_radians);
    Ok(Isometry3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_euler_angles(r.x, r.y, r.z),
    ))
}

/// The output format: `--to`, else the one the output's name says, else TUM.
fn output_format(args: &TransformArgs) -> TrajectoryFormat {
    if let Some(to) = args.to {
        return to.format();
    }
    let name = args
        .output
        .file_name()
        .map(|n| n.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if name.ends_with(".csv") {
        TrajectoryFormat::Euroc
    } else if name.ends_with(".kitti") || name.ends_with(".kitti.txt") {
        TrajectoryFormat::Kitti
    } else {
        TrajectoryFormat::Tum
    }
}

/// Where a KITTI input's times come from, and a note for the user when they were guessed.
fn kitti_times<'a>(args: &'a TransformArgs, beside: &'a Path) -> (KittiTimes<'a>, Option<String>) {
    if let Some(times) = &args.times {
        return (KittiTimes::File(times), None);
    }
    if let Some(rate) = args.rate {
        return (KittiTimes::Rate(rate), None);
    }
    if beside.is_file() {
        let note = format!("times of the KITTI poses from {}", beside.display());
        return (KittiTimes::File(beside), Some(note));
    }
    let note = format!(
        "{} has no times file ({} not found): pose i is at i seconds (give --times FILE or \
         --rate HZ)",
        args.input.display(),
        beside.display()
    );
    (KittiTimes::Rate(1.0), Some(note))
}

/// Run `rdhslam transform`.
pub fn run(args: &TransformArgs, quiet: bool) -> Result<()> {
    let new_world_from_world = transform_of(args)?;
    let from = match args.from {
        Some(f) => f.format(),
        None => detect_format(&args.input).context("give the input's format with --from")?,
    };
    if from != TrajectoryFormat::Kitti && (args.times.is_some() || args.rate.is_some()) {
        bail!(
            "--times and --rate give the times of a KITTI input; {} is read as {}",
            args.input.display(),
            from.name()
        );
    }
    let beside = times_path(&args.input);
    let (times, note) = kitti_times(args, &beside);
    if let (TrajectoryFormat::Kitti, Some(note), false) = (from, &note, quiet) {
        eprintln!("rdhslam: {note}");
    }
    let input = read_trajectory(&args.input, from, times)?;
    let mut output = input.transformed(&new_world_from_world);
    for pose in &mut output.poses {
        pose.timestamp += args.time_offset;
    }
    let to = output_format(args);
    let written = write_trajectory(&args.output, &output, to)?;
    if !quiet {
        let names: Vec<String> = written.iter().map(|p| p.display().to_string()).collect();
        println!(
            "wrote {} poses ({} -> {}) to {}",
            output.len(),
            from.name(),
            to.name(),
            names.join(" and ")
        );
    }
    Ok(())
}
