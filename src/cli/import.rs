//! `rdhslam import BAG SEQ`: a recorded bag written as a sequence folder (`rgb/`, `depth/`,
//! `thermal/`, `rgb.txt`, `depth.txt`, `thermal.txt`, and `calibration.yaml` from
//! `--calibration` or, with `--write-calibration`, a skeleton from the CameraInfo messages),
//! so every other subcommand works on it.
//!
//! Every image message of the chosen topics is written, paired or not: the folder reader pairs
//! them again by the same rule, so the folder gives the frames `run BAG` gives. Images are
//! named by their header stamps; depth is written as 16-bit PNG in the rig's `depth_factor`
//! units (millimetres without a calibration), colour and thermal as PNG, or as the recorded
//! JPEG/PNG bytes when they were compressed. The lists are written last, so an interrupted
//! import leaves no list naming a missing image.

use super::bag::{index_spinner, info_topics, message_bar, InfoTopicArgs, TopicArgs};
use anyhow::{bail, Context, Result};
use clap::Args;
use rdhslam::bag::calibration::{camera_from_info, first_camera_infos, CameraFromInfo};
use rdhslam::bag::decode::{self, ThermalScale, COMPRESSED_TYPE};
use rdhslam::bag::info::{bag_info, BagInfo};
use rdhslam::bag::msg::{decode_compressed, decode_header};
use rdhslam::bag::reader::TopicInfo;
use rdhslam::bag::{BagError, BagReader};
use rdhslam::core::atomic::write_atomic;
use rdhslam::core::calibration::calibration_path;
use rdhslam::core::sequence::{write_depth_png, write_gray16_png, write_gray_png, write_rgb_png};
use rdhslam::core::{
    Pose, Rig, Sequence, SequenceOptions, ThermalCamera, ThermalEncoding, ThermalImage,
    ThermalPolarity,
};
use std::collections::HashSet;
use std::path::{Path, PathBuf};

/// Arguments of `rdhslam import`.
#[derive(Debug, Args)]
pub struct ImportArgs {
    /// A ROS 1 .bag, a ROS 2 .mcap or .db3, or a ROS 2 bag folder (metadata.yaml).
    pub bag: PathBuf,
    /// The sequence folder to write (created; must be empty unless --force).
    pub sequence: PathBuf,
    /// Topics.
    #[command(flatten)]
    pub topics: TopicArgs,
    /// CameraInfo topics for --write-calibration.
    #[command(flatten)]
    pub info_topics: InfoTopicArgs,
    /// Write SEQUENCE/calibration.yaml from the CameraInfo messages: sizes, intrinsics,
    /// distortion (plumb_bob; rational_polynomial fitted); the extrinsics are identity
    /// placeholders for `rdhslam calibrate` to fill in.
    #[arg(long, conflicts_with = "calibration")]
    pub write_calibration: bool,
    /// The rig's calibration: copied into the folder; image sizes are checked against it and
    /// depth written in its depth_factor units.
    #[arg(long, value_name = "FILE")]
    pub calibration: Option<PathBuf>,
    /// Write into a folder that is not empty (files of the same names are replaced).
    #[arg(long)]
    pub force: bool,
}

const STREAMS: [&str; 3] = ["rgb", "depth", "thermal"];

/// One stream being written.
struct Stream {
    topic: String,
    list: Vec<u8>,
    names: HashSet<String>,
    written: usize,
}

/// Run `rdhslam import`.
pub fn run(args: &ImportArgs, quiet: bool) -> Result<()> {
    let spinner = index_spinner(quiet, "indexing");
    let info = bag_info(&args.bag, &mut |n| spinner.set_position(n))?;
    spinner.finish();
    let topics = args.topics.topics();
    let wanted: Vec<Option<String>> = vec![
        Some(topics.rgb.clone()),
        Some(topics.depth.clone()),
        topics.thermal.clone(),
    ];
    for (i, t) in wanted.iter().enumerate() {
        let Some(t) = t else { continue };
        if !info.topics.iter().any(|s| &s.name == t) {
            let flag = ["--rgb-topic", "--depth-topic", "--thermal-topic"][i];
            bail!(
                "{}: no {} topic {t} (choose one with {flag}); the bag has: {}",
                args.bag.display(),
                ["colour", "depth", "thermal"][i],
                listed(&info)
            );
        }
    }
    let mut notes = Vec::new();
    let rig = if args.write_calibration {
        Some(skeleton(args, &info, &mut notes)?)
    } else if let Some(c) = &args.calibration {
        Some(Rig::read(c).with_context(|| format!("reading the rig calibration {}", c.display()))?)
    } else {
        None
    };
    prepare_folder(&args.sequence, args.force)?;
    let depth_factor = rig.as_ref().map_or(1000.0, |r| r.depth_factor);
    let scale = rig.as_ref().and_then(|r| r.thermal).map(|t| ThermalScale {
        kelvin_per_count: args.topics.thermal_kelvin_per_count,
        temp_min: t.temp_min,
        temp_max: t.temp_max,
        polarity: t.polarity,
    });
    let keep_counts = rig.as_ref().is_some_and(Rig::has_radiometric_thermal);
    let sizes = rig.as_ref().map(|r| {
        [
            Some((r.rgb.width, r.rgb.height)),
            Some((r.depth.width, r.depth.height)),
            r.thermal.map(|t| (t.camera.width, t.camera.height)),
        ]
    });
    let mut streams: Vec<Option<Stream>> = wanted
        .iter()
        .enumerate()
        .map(|(i, t)| {
            t.as_ref().map(|topic| Stream {
                topic: topic.clone(),
                list: format!(
                    "# {} images from {} topic {topic}\n# timestamp filename\n",
                    STREAMS[i],
                    args.bag.display()
                )
                .into_bytes(),
                names: HashSet::new(),
                written: 0,
            })
        })
        .collect();
    let bar = message_bar(quiet, "importing");
    bar.set_length(info.messages);
    let mut reader = BagReader::open(&args.bag)?;
    let mut ordinals: Vec<usize> = Vec::new();
    let mut damage = None;
    loop {
        let m = match reader.next_message() {
            Ok(Some(m)) => m,
            Ok(None) => break,
            Err(e @ BagError::Damaged { .. }) => {
                damage = Some(e.to_string());
                break;
            }
            Err(e) => return Err(e.into()),
        };
        if ordinals.len() <= m.topic {
            ordinals.resize(m.topic + 1, 0);
        }
        let ordinal = ordinals[m.topic];
        ordinals[m.topic] += 1;
        bar.set_position(m.index + 1);
        let topic = reader.topics()[m.topic].clone();
        let Some(s) = streams
            .iter()
            .position(|s| s.as_ref().is_some_and(|s| s.topic == topic.name))
        else {
            continue;
        };
        let err = |e: String| BagError::Message {
            path: args.bag.clone(),
            topic: topic.name.clone(),
            index: ordinal,
            message: e,
        };
        let header = decode_header(&m.data, topic.serialization).map_err(err)?;
        let stream = streams[s].as_mut().context("internal: stream")?;
        let mut name = format!("{:.6}", header.seconds());
        if stream.names.contains(&name) {
            name = format!("{name}_{ordinal}");
        }
        let want = sizes.as_ref().and_then(|z| z[s]);
        let file = write_image(
            &args.sequence,
            STREAMS[s],
            &name,
            &m.data,
            &topic,
            depth_factor,
            (scale.as_ref(), keep_counts),
            want,
        )
        .map_err(err)?;
        stream.names.insert(name);
        stream.written += 1;
        let line = format!(
            "{} {file}\n",
            rdhslam::bag::msg::stamp_text(header.sec, header.nanosec)
        );
        stream.list.extend_from_slice(line.as_bytes());
    }
    bar.finish();
    for (i, s) in streams.iter().enumerate() {
        if let Some(s) = s {
            let path = args.sequence.join(format!("{}.txt", STREAMS[i]));
            write_atomic(&path, &s.list)?;
        }
    }
    if let Some(r) = &rig {
        if args.write_calibration {
            write_skeleton(&calibration_path(&args.sequence), r, &notes)?;
        } else {
            r.write(&calibration_path(&args.sequence))?;
        }
    }
    let written: Vec<String> = streams
        .iter()
        .enumerate()
        .filter_map(|(i, s)| {
            s.as_ref()
                .map(|s| format!("{} {} ({})", s.written, STREAMS[i], s.topic))
        })
        .collect();
    if let Some(d) = &damage {
        eprintln!("rdhslam: warning: {d}; imported the messages before the damage");
    }
    if !quiet {
        println!(
            "wrote {} to {}",
            written.join(", "),
            args.sequence.display()
        );
        for n in &notes {
            println!("{n}");
        }
        match Sequence::open(&args.sequence, &SequenceOptions::default()) {
            Ok(seq) => println!(
                "{} frames (depth images without a partner: {})",
                seq.len(),
                seq.dropped
            ),
            Err(e) => println!("the folder has no frame yet: {e}"),
        }
    }
    Ok(())
}

fn listed(info: &BagInfo) -> String {
    info.topics
        .iter()
        .map(|t| format!("{} ({}, {} messages)", t.name, t.msg_type, t.count))
        .collect::<Vec<_>>()
        .join(", ")
}

fn prepare_folder(dir: &Path, force: bool) -> Result<()> {
    if dir.exists() {
        let non_empty = std::fs::read_dir(dir)
            .with_context(|| format!("{}: cannot read the folder", dir.display()))?
            .next()
            .is_some();
        if non_empty && !force {
            bail!(
                "{}: the folder is not empty (use --force to write into it)",
                dir.display()
            );
        }
    }
    for sub in STREAMS {
        let d = dir.join(sub);
        std::fs::create_dir_all(&d).with_context(|| format!("cannot create {}", d.display()))?;
    }
    Ok(())
}

/// Decode one image message, check its size and write it; returns the file's name relative
/// to the folder.
#[allow(clippy::too_many_arguments)]
fn write_image(
    root: &Path,
    stream: &str,
    name: &str,
    data: &[u8],
    topic: &TopicInfo,
    depth_factor: f64,
    (scale, keep_counts): (Option<&ThermalScale>, bool),
    want: Option<(usize, usize)>,
) -> std::result::Result<String, String> {
    let check = |got: (usize, usize)| match want {
        Some(w) if w != got => Err(format!(
            "image is {}x{}, the calibration says {}x{}",
            got.0, got.1, w.0, w.1
        )),
        _ => Ok(()),
    };
    let compressed = topic.msg_type == COMPRESSED_TYPE;
    let io = |e: rdhslam::core::CoreError| e.to_string();
    match stream {
        "depth" => {
            let img = decode::depth(data, topic, depth_factor)?;
            check(img.size())?;
            let file = format!("depth/{name}.png");
            write_depth_png(&root.join(&file), &img).map_err(io)?;
            Ok(file)
        }
        "rgb" => {
            let img = decode::rgb(data, topic)?;
            check(img.size())?;
            if compressed {
                return write_recorded(root, stream, name, data, topic);
            }
            let file = format!("rgb/{name}.png");
            write_rgb_png(&root.join(&file), &img).map_err(io)?;
            Ok(file)
        }
        _ => {
            let img = decode::thermal(data, topic, scale, keep_counts)?;
            check(img.size())?;
            let file = format!("thermal/{name}.png");
            match &img {
                ThermalImage::Grey8(g) => write_gray_png(&root.join(&file), g),
                ThermalImage::Counts16(c) => write_gray16_png(&root.join(&file), c),
            }
            .map_err(io)?;
            Ok(file)
        }
    }
}

/// A recorded JPEG or PNG kept byte for byte (the folder reader decodes it as `run` would).
fn write_recorded(
    root: &Path,
    stream: &str,
    name: &str,
    data: &[u8],
    topic: &TopicInfo,
) -> std::result::Result<String, String> {
    let c = decode_compressed(data, topic.serialization, false)?;
    let ext = if c.data.starts_with(b"\x89PNG") {
        "png"
    } else {
        "jpg"
    };
    let file = format!("{stream}/{name}.{ext}");
    write_atomic(&root.join(&file), &c.data).map_err(|e| e.to_string())?;
    Ok(file)
}

/// The calibration skeleton from the CameraInfo messages.
fn skeleton(args: &ImportArgs, info: &BagInfo, notes: &mut Vec<String>) -> Result<Rig> {
    let (rgb_t, depth_t, thermal_t) = info_topics(&args.topics, &args.info_topics);
    let mut names = vec![rgb_t.as_str(), depth_t.as_str()];
    if let Some(t) = &thermal_t {
        names.push(t.as_str());
    }
    let infos = first_camera_infos(&args.bag, &names)?;
    let image_topics = [
        args.topics.rgb_topic.clone(),
        args.topics.depth_topic.clone(),
        args.topics.thermal_topic.clone().unwrap_or_default(),
    ];
    let mut cams: Vec<CameraFromInfo> = Vec::new();
    for (i, ci) in infos.iter().enumerate() {
        let cam = camera_from_info(ci, names[i], &image_topics[i])
            .map_err(|e| anyhow::anyhow!("{}: {e}", args.bag.display()))?;
        // The CameraInfo must describe the images it sits beside.
        if let Some(stats) = info.topics.iter().find(|t| t.name == image_topics[i]) {
            let size = format!("{}x{}", cam.camera.width, cam.camera.height);
            if !stats.sizes.is_empty() && !stats.sizes.contains(&size) {
                bail!(
                    "{}: topic {}: CameraInfo says {size}, the images on {} are {}",
                    args.bag.display(),
                    names[i],
                    image_topics[i],
                    stats.sizes.join(", ")
                );
            }
        }
        if cam.fit_error_px > 0.0 {
            notes.push(format!(
                "{}: rational_polynomial distortion fitted with k1 k2 p1 p2 k3, worst error {:.3} px",
                cam.topic, cam.fit_error_px
            ));
        }
        cams.push(cam);
    }
    // A thermal topic of 16-bit counts is a radiometric camera: import keeps its counts.
    let thermal_is_16bit = info
        .topics
        .iter()
        .find(|t| t.name == image_topics[2])
        .is_some_and(|t| t.encodings.iter().any(|e| e == "mono16" || e == "16UC1"));
    let encoding = if thermal_is_16bit {
        ThermalEncoding::Radiometric16 {
            kelvin_per_count: args.topics.thermal_kelvin_per_count,
            kelvin_offset: 0.0,
        }
    } else {
        ThermalEncoding::Agc8
    };
    let thermal = cams.get(2).map(|c| ThermalCamera {
        camera: c.camera,
        thermal_from_depth: Pose::identity(),
        polarity: ThermalPolarity::BlackHot,
        temp_min: 20.0,
        temp_max: 45.0,
        encoding,
    });
    Ok(Rig {
        depth: cams[1].camera,
        depth_factor: 1000.0,
        rgb: cams[0].camera,
        rgb_from_depth: Pose::identity(),
        thermal,
    })
}

/// Write the skeleton with comments that say what is placeholder.
fn write_skeleton(path: &Path, rig: &Rig, notes: &[String]) -> Result<()> {
    let yaml = rig.to_yaml()?;
    let mut head = String::from(
        "# Skeleton written by `rdhslam import --write-calibration` from the bag's CameraInfo\n\
         # messages: sizes, intrinsics and distortion are the drivers'. R_d_rgb/t_d_rgb and\n\
         # R_d_t/t_d_t are PLACEHOLDERS (identity): run `rdhslam calibrate` for the extrinsics.\n\
         # thermal_polarity and thermal_temp_min/max are the FLIR T1040 defaults: check them.\n",
    );
    for n in notes {
        head.push_str(&format!("# {n}\n"));
    }
    let text = match yaml.split_once('\n') {
        Some((first, rest)) => format!("{first}\n{head}{rest}"),
        None => yaml,
    };
    write_atomic(path, text.as_bytes())?;
    Ok(())
}
