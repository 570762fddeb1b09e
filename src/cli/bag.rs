//! `rdhslam bag`: what a recorded bag holds (`bag info`), and a dry run that reads and
//! decodes every frame (`bag frames`) — the reading benchmark, which also reports the peak
//! resident memory. The topic flags shared by `run`, `import` and `bag frames` live here.

use super::progress::Progress;
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use rdhslam::bag::frames::{camera_info_topic, DEFAULT_DEPTH_TOPIC, DEFAULT_RGB_TOPIC};
use rdhslam::bag::info::bag_info;
use rdhslam::bag::{BagFrames, FrameOptions, PairingReport, Topics};
use rdhslam::pipeline::source::{calibration_of, BagInput};
use std::path::PathBuf;

/// The topics of a bag (iai_kinect2's names by default).
#[derive(Debug, Clone, Args)]
pub struct TopicArgs {
    /// Colour topic: sensor_msgs/Image (rgb8, bgr8, rgba8, bgra8, mono8) or CompressedImage
    /// (jpeg, png), e.g. iai_kinect2's /kinect2/{hd,qhd,sd}/image_color[_rect][/compressed].
    #[arg(long, value_name = "TOPIC", default_value = DEFAULT_RGB_TOPIC)]
    pub rgb_topic: String,
    /// Depth topic: sensor_msgs/Image 16UC1 (millimetres) or 32FC1 (metres), or
    /// CompressedImage compressedDepth (PNG). The unit comes from the encoding.
    #[arg(long, value_name = "TOPIC", default_value = DEFAULT_DEPTH_TOPIC)]
    pub depth_topic: String,
    /// Thermal topic (mono8 AGC video, or mono16 radiometric counts), e.g. a FLIR GigE
    /// driver's /flir_gige/image_raw. Needed for the thermal mask.
    #[arg(long, value_name = "TOPIC")]
    pub thermal_topic: Option<String>,
    /// Kelvin per count of mono16 thermal images (FLIR TemperatureLinear resolution 0.01 or
    /// 0.1); they are mapped to grey through the rig's thermal temperature range.
    #[arg(long, value_name = "K", default_value_t = 0.01)]
    pub thermal_kelvin_per_count: f64,
}

impl TopicArgs {
    /// The topics.
    pub fn topics(&self) -> Topics {
        Topics {
            rgb: self.rgb_topic.clone(),
            depth: self.depth_topic.clone(),
            thermal: self.thermal_topic.clone(),
        }
    }

    /// How the pipeline reads the bag.
    pub fn bag_input(&self) -> BagInput {
        BagInput {
            topics: self.topics(),
            thermal_kelvin_per_count: self.thermal_kelvin_per_count,
        }
    }
}

/// The CameraInfo topics (default: `camera_info` beside each image topic).
#[derive(Debug, Clone, Args)]
pub struct InfoTopicArgs {
    /// Colour CameraInfo topic (default: beside --rgb-topic, /kinect2/hd/camera_info).
    #[arg(long, value_name = "TOPIC")]
    pub rgb_info_topic: Option<String>,
    /// Depth CameraInfo topic (default: beside --depth-topic, /kinect2/sd/camera_info).
    #[arg(long, value_name = "TOPIC")]
    pub depth_info_topic: Option<String>,
    /// Thermal CameraInfo topic (default: beside --thermal-topic).
    #[arg(long, value_name = "TOPIC")]
    pub thermal_info_topic: Option<String>,
}

/// Arguments of `rdhslam bag`.
#[derive(Debug, Args)]
pub struct BagArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: BagCommand,
}

/// The `bag` subcommands.
#[derive(Debug, Subcommand)]
pub enum BagCommand {
    /// List a bag's topics: message type, count, rate, encodings and image sizes.
    Info(InfoArgs),
    /// Read and decode every frame of a bag as `run` would (pairing, decoding, size checks)
    /// without tracking: counts, reading speed and peak resident memory.
    Frames(FramesArgs),
}

/// Arguments of `rdhslam bag info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// A ROS 1 .bag, a ROS 2 .mcap or .db3, or a ROS 2 bag folder (metadata.yaml).
    pub bag: PathBuf,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `rdhslam bag frames`.
#[derive(Debug, Args)]
pub struct FramesArgs {
    /// The bag.
    pub bag: PathBuf,
    /// Rig calibration: image sizes are checked against it and depth is converted into its
    /// depth_factor units (default: none, millimetres, no size check).
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
    /// Topics.
    #[command(flatten)]
    pub topics: TopicArgs,
    /// Print JSON instead of a line.
    #[arg(long)]
    pub json: bool,
}

/// Progress over a bag's messages.
pub fn message_bar(quiet: bool, what: &str) -> Progress {
    Progress::new(what, "messages", 0, quiet)
}

/// Progress of the first pass through a bag (its length is not known yet).
pub fn index_spinner(quiet: bool, what: &str) -> Progress {
    Progress::new(what, "messages", 0, quiet)
}

/// The line of a run summary or import about a bag's pairing.
pub fn pairing_summary(r: &PairingReport) -> String {
    let mut s = format!(
        "{}: {} messages, {} frames; unpaired: depth {} of {}, colour {} of {}",
        r.kind,
        r.messages,
        r.frames,
        r.depth.unpaired,
        r.depth.messages,
        r.rgb.unpaired,
        r.rgb.messages
    );
    if let Some(t) = &r.thermal {
        s.push_str(&format!(", thermal {} of {}", t.unpaired, t.messages));
    }
    s
}

/// Peak resident memory of this process, bytes (Linux `VmHWM`).
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Run `rdhslam bag`.
pub fn run(args: &BagArgs, quiet: bool) -> Result<()> {
    match &args.command {
        BagCommand::Info(a) => info(a, quiet),
        BagCommand::Frames(a) => frames(a, quiet),
    }
}

fn info(args: &InfoArgs, quiet: bool) -> Result<()> {
    let bar = index_spinner(quiet || args.json, "reading");
    let info = bag_info(&args.bag, &mut |n| bar.set_position(n))?;
    bar.finish();
    if args.json {
        println!("{}", serde_json::to_string_pretty(&info)?);
    } else {
        print!("{}", info.to_text());
    }
    Ok(())
}

fn frames(args: &FramesArgs, quiet: bool) -> Result<()> {
    let start = std::time::Instant::now();
    let rig = match &args.calibration {
        Some(_) => {
            let path = calibration_of(&args.bag, args.calibration.as_deref())?;
            Some(
                rdhslam::core::Rig::read(&path)
                    .with_context(|| format!("reading the rig calibration {}", path.display()))?,
            )
        }
        None => None,
    };
    let options = FrameOptions {
        topics: args.topics.topics(),
        max_time_diff: rdhslam::core::SequenceOptions::default().max_time_diff,
        depth_factor: rig.as_ref().map_or(1000.0, |r| r.depth_factor),
        thermal_scale: rig.as_ref().and_then(|r| r.thermal).map(|t| {
            rdhslam::bag::decode::ThermalScale {
                kelvin_per_count: args.topics.thermal_kelvin_per_count,
                temp_min: t.temp_min,
                temp_max: t.temp_max,
                polarity: t.polarity,
            }
        }),
        thermal_counts: rig
            .as_ref()
            .is_some_and(rdhslam::core::Rig::has_radiometric_thermal),
        sizes: rig.as_ref().map(rdhslam::bag::frames::ImageSizes::of),
    };
    let spinner = index_spinner(quiet || args.json, "indexing");
    let mut bag = BagFrames::open(&args.bag, &options, &mut |n| spinner.set_position(n))?;
    spinner.finish();
    let bar = message_bar(quiet || args.json, "decoding");
    bar.set_length(bag.total_messages());
    let mut depth_valid = 0usize;
    for i in 0..bag.len() {
        let f = bag.frame(i)?;
        depth_valid += f.depth.data.iter().filter(|d| **d > 0).count();
        bar.set_position(bag.messages_read());
    }
    bar.finish();
    let wall = start.elapsed().as_secs_f64();
    let report = bag.report().clone();
    let peak = peak_rss_bytes();
    if args.json {
        let doc = serde_json::json!({
            "bag": report,
            "wall_s": wall,
            "frames_per_s": report.frames as f64 / wall.max(1e-9),
            "depth_valid_pixels": depth_valid,
            "peak_rss_bytes": peak,
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        println!("{}", pairing_summary(&report));
        if let Some(d) = &report.damage {
            println!("damaged: {d}");
        }
        println!(
            "decoded {} frames in {wall:.1} s ({:.1} frames/s); peak resident memory {}",
            report.frames,
            report.frames as f64 / wall.max(1e-9),
            peak.map_or("unknown".to_string(), |b| format!(
                "{:.1} MB",
                b as f64 / 1e6
            ))
        );
    }
    Ok(())
}

/// The CameraInfo topics to read for a calibration skeleton: (rgb, depth, thermal).
pub fn info_topics(topics: &TopicArgs, info: &InfoTopicArgs) -> (String, String, Option<String>) {
    (
        info.rgb_info_topic
            .clone()
            .unwrap_or_else(|| camera_info_topic(&topics.rgb_topic)),
        info.depth_info_topic
            .clone()
            .unwrap_or_else(|| camera_info_topic(&topics.depth_topic)),
        topics.thermal_topic.as_ref().map(|t| {
            info.thermal_info_topic
                .clone()
                .unwrap_or_else(|| camera_info_topic(t))
        }),
    )
}
