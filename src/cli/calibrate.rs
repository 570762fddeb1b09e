//! `rdhslam calibrate`: joint calibration of the RGB, IR (= depth) and thermal cameras from
//! chessboard views (paper §1.1–1.3), or of any set of cameras (a stereo pair, one camera).

use super::progress::Progress;
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use rdh_calib::{
    calibrate, detect_views, match_by_lists, match_by_name, write_outputs, Board, CalibOptions,
    CameraSource, DetectOptions, IntrinsicsOptions, ThermalSettings, ViewSet,
};
use rdh_core::{Rig, ThermalPolarity};
use std::path::{Path, PathBuf};

/// Grey-value polarity of the thermal images, written into the calibration file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Polarity {
    /// Hot is dark (the FLIR T1040 default and the paper's mode).
    #[value(name = "black_hot", alias = "black-hot")]
    BlackHot,
    /// Hot is bright.
    #[value(name = "white_hot", alias = "white-hot")]
    WhiteHot,
}

/// How the images are named (shown by `--help`).
const MODES: &str = "\
Three ways to name the images:

  rig (default)  INPUT holds ir/, rgb/ and thermal/ with images of the same moments, matched
                 by file name, or by timestamp when the lists ir.txt, rgb.txt, thermal.txt
                 (`timestamp path` lines) are in INPUT; --ir/--rgb/--thermal override the
                 folders. Writes calibration.yaml (the rig file; reference frame = the IR/depth
                 camera), calibration_report.json and calibration_worst_view.png.
  --left/--right a stereo pair; left is the reference. Writes the report and the picture.
  --camera       NAME=PATH, repeated: any cameras, the first is the reference.

A PATH is a folder (every PNG/JPEG; the view is the file stem) or a folder with a file pattern
holding one `*` (e.g. opencv-calib/left*.jpg; the view is what `*` matched, so left01.jpg and
right01.jpg are view 01). A view whose board is not completely found is dropped for that
camera and reported; every camera and every camera pair needs at least 3 views.

Examples:
  rdhslam calibrate calib_set/
  rdhslam calibrate --left 'data/left*.jpg' --right 'data/right*.jpg' --board 9x6 \\
      --square-mm 25 --tangential --k3 --fix-aspect-ratio --out out/";

/// Arguments of `rdhslam calibrate` (see [`MODES`]).
#[derive(Debug, Args)]
#[command(after_long_help = MODES)]
pub struct CalibrateArgs {
    /// Calibration set folder with ir/, rgb/, thermal/ (rig mode); also the default output
    /// folder.
    pub input: Option<PathBuf>,
    /// IR (= depth) camera images: folder or folder/pattern* (default INPUT/ir).
    #[arg(long, value_name = "PATH")]
    pub ir: Option<PathBuf>,
    /// RGB camera images (default INPUT/rgb).
    #[arg(long, value_name = "PATH")]
    pub rgb: Option<PathBuf>,
    /// Thermal camera images (default INPUT/thermal).
    #[arg(long, value_name = "PATH")]
    pub thermal: Option<PathBuf>,
    /// Rig without a thermal camera: calibrate IR and RGB only.
    #[arg(long, conflicts_with = "thermal")]
    pub no_thermal: bool,
    /// Stereo mode: the left (reference) camera's images.
    #[arg(long, value_name = "PATH", requires = "right")]
    pub left: Option<PathBuf>,
    /// Stereo mode: the right camera's images.
    #[arg(long, value_name = "PATH", requires = "left")]
    pub right: Option<PathBuf>,
    /// Generic mode: a camera as NAME=PATH; repeat for more cameras, the first is the
    /// reference. One camera gives intrinsics only.
    #[arg(long = "camera", value_name = "NAME=PATH")]
    pub cameras: Vec<String>,
    /// Match views by file name even when timestamp lists are present.
    #[arg(long)]
    pub by_name: bool,
    /// Largest time difference when matching views by timestamp lists, seconds.
    #[arg(long, default_value_t = 0.02, value_name = "S")]
    pub max_time_diff: f64,
    /// Inner corners of the board, COLSxROWS (the paper's 7x4-square board has 6x3).
    #[arg(long, default_value = "6x3", value_name = "COLSxROWS")]
    pub board: String,
    /// Side of a board square, millimetres.
    #[arg(long, default_value_t = 30.0, value_name = "MM")]
    pub square_mm: f64,
    /// Also estimate the tangential distortion p1, p2 (default: k1, k2 only).
    #[arg(long)]
    pub tangential: bool,
    /// Also estimate the radial k3.
    #[arg(long)]
    pub k3: bool,
    /// Keep fx = fy (OpenCV's CALIB_FIX_ASPECT_RATIO).
    #[arg(long)]
    pub fix_aspect_ratio: bool,
    /// Use only the plain chessboard detector (no inverted / CLAHE / stretched / sector-based
    /// fallbacks).
    #[arg(long)]
    pub no_fallbacks: bool,
    /// Thermal polarity written into calibration.yaml.
    #[arg(long, value_enum, default_value_t = Polarity::BlackHot)]
    pub polarity: Polarity,
    /// Temperature of the cold grey end, °C (calibration.yaml).
    #[arg(
        long,
        default_value_t = 20.0,
        value_name = "C",
        allow_hyphen_values = true
    )]
    pub temp_min: f64,
    /// Temperature of the hot grey end, °C (calibration.yaml).
    #[arg(
        long,
        default_value_t = 45.0,
        value_name = "C",
        allow_hyphen_values = true
    )]
    pub temp_max: f64,
    /// Depth PNG units per metre (calibration.yaml; 1000 = millimetres).
    #[arg(long, default_value_t = 1000.0)]
    pub depth_factor: f64,
    /// Keep the intrinsics of a calibration file (docs/formats.md, e.g. from per-camera
    /// sessions) fixed and estimate only the board poses and the extrinsics (rig mode: its
    /// depth, rgb and thermal cameras are used for ir, rgb and thermal).
    #[arg(long, value_name = "FILE")]
    pub intrinsics: Option<PathBuf>,
    /// Output folder for calibration.yaml, calibration_report.json and
    /// calibration_worst_view.png (created if needed; default INPUT, else the current folder).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

fn parse_board(text: &str, square_mm: f64) -> Result<Board> {
    let (c, r) = text
        .split_once(['x', 'X'])
        .with_context(|| format!("--board `{text}`: expected COLSxROWS, e.g. 6x3"))?;
    let parse = |s: &str| {
        s.trim()
            .parse::<usize>()
            .with_context(|| format!("--board `{text}`: `{s}` is not a count"))
    };
    Ok(Board::new(parse(c)?, parse(r)?, square_mm / 1000.0)?)
}

/// Which cameras, and whether they make a rig.
#[derive(Debug, Clone, PartialEq)]
struct Plan {
    sources: Vec<CameraSource>,
    rig: bool,
    thermal: bool,
    /// Timestamp lists to match by (rig mode with lists present).
    lists: Option<Vec<(String, PathBuf)>>,
}

fn plan(args: &CalibrateArgs) -> Result<Plan> {
    let rig_flags = args.ir.is_some() || args.rgb.is_some() || args.thermal.is_some();
    let stereo = args.left.is_some();
    let generic = !args.cameras.is_empty();
    let rig = rig_flags || args.input.is_some();
    let modes = [rig || (!stereo && !generic), stereo, generic];
    if modes.iter().filter(|m| **m).count() > 1 {
        bail!("give either a rig (INPUT, --ir/--rgb/--thermal), or --left/--right, or --camera, not several (the output folder is --out)");
    }
    if stereo {
        let (Some(left), Some(right)) = (&args.left, &args.right) else {
            bail!("--left and --right go together");
        };
        return Ok(Plan {
            sources: vec![
                CameraSource::new("left", left),
                CameraSource::new("right", right),
            ],
            rig: false,
            thermal: false,
            lists: None,
        });
    }
    if generic {
        let sources = args
            .cameras
            .iter()
            .map(|c| {
                let (name, path) = c
                    .split_once('=')
                    .filter(|(n, p)| !n.is_empty() && !p.is_empty())
                    .with_context(|| format!("--camera `{c}`: expected NAME=PATH"))?;
                Ok(CameraSource::new(name, path))
            })
            .collect::<Result<Vec<_>>>()?;
        for (i, s) in sources.iter().enumerate() {
            if sources[..i].iter().any(|o| o.name == s.name) {
                bail!("--camera: the name `{}` is given twice", s.name);
            }
        }
        return Ok(Plan {
            sources,
            rig: false,
            thermal: false,
            lists: None,
        });
    }
    let folder = |name: &str, given: &Option<PathBuf>| -> Result<PathBuf> {
        match (given, &args.input) {
            (Some(p), _) => Ok(p.clone()),
            (None, Some(input)) => Ok(input.join(name)),
            (None, None) => bail!("no images: give INPUT (a folder with ir/, rgb/, thermal/), --{name}, --left/--right or --camera"),
        }
    };
    let thermal = !args.no_thermal;
    let mut sources = vec![
        CameraSource::new("ir", folder("ir", &args.ir)?),
        CameraSource::new("rgb", folder("rgb", &args.rgb)?),
    ];
    if thermal {
        sources.push(CameraSource::new(
            "thermal",
            folder("thermal", &args.thermal)?,
        ));
    }
    let lists = match (&args.input, args.by_name || rig_flags) {
        (Some(input), false) => {
            let lists: Vec<(String, PathBuf)> = sources
                .iter()
                .map(|s| (s.name.clone(), input.join(format!("{}.txt", s.name))))
                .collect();
            lists.iter().all(|(_, p)| p.is_file()).then_some(lists)
        }
        _ => None,
    };
    Ok(Plan {
        sources,
        rig: true,
        thermal,
        lists,
    })
}

fn views(plan: &Plan, max_time_diff: f64) -> Result<ViewSet> {
    Ok(match &plan.lists {
        Some(lists) => match_by_lists(lists, max_time_diff)?,
        None => match_by_name(&plan.sources)?,
    })
}

fn progress_bar(quiet: bool) -> Progress {
    Progress::new("detecting", "images", 0, quiet)
}

/// Run `rdhslam calibrate`.
pub fn run(args: &CalibrateArgs, quiet: bool) -> Result<()> {
    let temps_ok = args.temp_min.is_finite() && args.temp_max.is_finite();
    if !temps_ok || args.temp_max <= args.temp_min {
        bail!(
            "--temp-max ({}) must be above --temp-min ({})",
            args.temp_max,
            args.temp_min
        );
    }
    if !(args.depth_factor.is_finite() && args.depth_factor > 0.0) {
        bail!("--depth-factor must be positive");
    }
    let board = parse_board(&args.board, args.square_mm)?;
    let plan = plan(args)?;
    let options = CalibOptions {
        board,
        detect: DetectOptions {
            fallbacks: !args.no_fallbacks,
            ..Default::default()
        },
        intrinsics: IntrinsicsOptions {
            tangential: args.tangential,
            k3: args.k3,
            fix_aspect_ratio: args.fix_aspect_ratio,
        },
    };
    let set = views(&plan, args.max_time_diff)?;
    if !quiet {
        let how = if plan.lists.is_some() {
            "by timestamp"
        } else {
            "by name"
        };
        println!(
            "{} views of {} camera(s) matched {how}; board {}x{} inner corners, {} mm squares",
            set.names.len(),
            set.cameras.len(),
            board.cols,
            board.rows,
            args.square_mm
        );
    }
    let bar = progress_bar(quiet);
    let mut observations = detect_views(&set, &options, &mut |p| {
        bar.set_length(p.total);
        bar.set_position(p.done);
        bar.set_message(format!("{} {}", p.camera, p.view));
    })?;
    bar.finish();
    if let Some(file) = &args.intrinsics {
        if !plan.rig {
            bail!("--intrinsics works in rig mode only");
        }
        let given = Rig::read(file)
            .with_context(|| format!("reading the intrinsics from {}", file.display()))?;
        for obs in &mut observations {
            obs.known = match obs.name.as_str() {
                "ir" => Some(given.depth),
                "rgb" => Some(given.rgb),
                "thermal" => given.thermal.map(|t| t.camera),
                _ => None,
            };
        }
    }
    let calibration = calibrate(&set.names, &observations, &options)?;
    let rig = if plan.rig {
        let settings = ThermalSettings {
            polarity: match args.polarity {
                Polarity::BlackHot => ThermalPolarity::BlackHot,
                Polarity::WhiteHot => ThermalPolarity::WhiteHot,
            },
            temp_min: args.temp_min,
            temp_max: args.temp_max,
        };
        let thermal = plan.thermal.then_some(("thermal", settings));
        Some(calibration.to_rig("ir", "rgb", thermal, args.depth_factor)?)
    } else {
        None
    };
    let out: PathBuf = match (&args.out, &args.input) {
        (Some(o), _) => o.clone(),
        (None, Some(i)) => i.clone(),
        (None, None) => Path::new(".").to_path_buf(),
    };
    let outputs = write_outputs(&calibration, rig.as_ref(), &out)
        .with_context(|| format!("writing the results into {}", out.display()))?;
    if !quiet {
        print!("{}", calibration.table());
        if let Some(p) = &outputs.calibration {
            println!("wrote {}", p.display());
        }
        println!("wrote {}", outputs.report.display());
        if let Some(p) = &outputs.worst_view {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[command(flatten)]
        args: CalibrateArgs,
    }

    fn args(line: &[&str]) -> CalibrateArgs {
        Cli::try_parse_from(std::iter::once("calibrate").chain(line.iter().copied()))
            .unwrap()
            .args
    }

    #[test]
    fn modes_and_board_parse() {
        let p = plan(&args(&["set"])).unwrap();
        assert!(p.rig && p.thermal);
        assert_eq!(p.sources[2].path, Path::new("set/thermal"));
        let p = plan(&args(&["set", "--no-thermal", "--rgb", "x/c*.png"])).unwrap();
        assert_eq!(p.sources.len(), 2);
        assert_eq!(p.sources[1].path, Path::new("x/c*.png"));
        let p = plan(&args(&["--left", "d/left*.jpg", "--right", "d/right*.jpg"])).unwrap();
        assert_eq!((p.sources[0].name.as_str(), p.rig), ("left", false));
        let p = plan(&args(&["--camera", "a=x", "--camera", "b=y"])).unwrap();
        assert_eq!(p.sources[1], CameraSource::new("b", "y"));
        assert!(plan(&args(&["--camera", "a=x", "--camera", "a=y"])).is_err());
        assert!(plan(&args(&["--camera", "a"])).is_err());
        assert!(plan(&args(&["set", "--camera", "a=x"])).is_err());
        assert!(plan(&args(&[])).is_err());
        assert!(Cli::try_parse_from(["calibrate", "--left", "x"]).is_err());
        let b = parse_board("9x6", 25.0).unwrap();
        assert_eq!((b.cols, b.rows, b.square), (9, 6, 0.025));
        assert!(parse_board("9by6", 25.0).is_err());
        assert!(parse_board("4x4", 25.0).is_err());
    }
}
