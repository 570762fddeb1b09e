//! Writing a synthetic sequence folder (the docs/formats.md layout plus ground truth).
//!
//! Layout of `OUT/` (image names are the image's timestamp with six decimals, `.png`):
//!
//! | path | content |
//! |---|---|
//! | `rgb/`, `rgb.txt` | colour images (8-bit RGB PNG) and their TUM-style list |
//! | `depth/`, `depth.txt` | depth (16-bit PNG, millimetres, 0 = no measurement), Kinect V2 model |
//! | `thermal/`, `thermal.txt` | thermal images (8-bit grey PNG, the rig's polarity and range; 16-bit counts with radiometric output) |
//! | `calibration.yaml` | the rig (what a user would calibrate), via `Rig::write` |
//! | `truth.yaml` | the true rig (same keys) plus `synth_*` keys: preset, seed, timing, noise |
//! | `groundtruth.txt` | depth camera `world_from_cam` at the depth timestamps (TUM) |
//! | `groundtruth_rgb.txt`, `groundtruth_thermal.txt` | colour / thermal camera poses at their own timestamps |
//! | `mask/`, `mask.txt` | true person masks in the depth frame (255 = person), named like the depth image |
//! | `depth_true/` | noise-free depth (mm, no range limits) |
//! | `registered_rgb/`, `registered_rgb_valid/` | noise-free colour of each depth pixel's surface, 255 where the colour camera sees it |
//! | `registered_thermal/`, `registered_thermal_valid/` | noise-free, blur-free thermal grey of each depth pixel, 255 where the thermal camera sees it |
//! | `truth.txt` | per depth frame: `timestamp mask depth_true registered_rgb registered_rgb_valid registered_thermal registered_thermal_valid` |
//! | `people.jsonl` | per depth frame, every person's body parts in world coordinates (see [`crate::people::PeopleFrame`]) |
//! | `synth.json` | the configuration and summary numbers |

use crate::people::PeopleFrame;
use crate::world::{pose_parts, FrameImages, SequenceConfig, World};
use crate::{Result, SynthError};
use rayon::prelude::*;
use rdh_core::atomic::write_atomic;
use rdh_core::image::{DepthMmImage, GrayImage, RgbImage};
use rdh_core::tum::write_tum;
use rdh_core::{StampedPose, ThermalImage, Trajectory};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Image folders of a sequence.
pub const IMAGE_DIRS: [&str; 9] = [
    "rgb",
    "depth",
    "thermal",
    "mask",
    "depth_true",
    "registered_rgb",
    "registered_rgb_valid",
    "registered_thermal",
    "registered_thermal_valid",
];

/// Files written at the top of a sequence folder.
pub const TOP_FILES: [&str; 12] = [
    "rgb.txt",
    "depth.txt",
    "thermal.txt",
    "mask.txt",
    "truth.txt",
    "calibration.yaml",
    "truth.yaml",
    "groundtruth.txt",
    "groundtruth_rgb.txt",
    "groundtruth_thermal.txt",
    "people.jsonl",
    "synth.json",
];

/// Summary of a written sequence.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SequenceSummary {
    /// Frames written.
    pub frames: usize,
    /// Length of the depth camera's path, metres.
    pub path_length: f64,
    /// Mean share of depth pixels on people.
    pub mean_person_share: f64,
    /// Largest share of depth pixels on people.
    pub max_person_share: f64,
    /// Mean share of depth pixels with a measurement.
    pub mean_valid_depth: f64,
}

/// Prepare `out`: create it, or refuse a non-empty folder unless `overwrite` (then the files
/// this writer produces are removed first; nothing else is touched).
pub fn prepare_output(out: &Path, dirs: &[&str], files: &[&str], overwrite: bool) -> Result<()> {
    if out.exists() {
        if !out.is_dir() {
            return Err(SynthError::Output {
                path: out.to_path_buf(),
                message: "exists and is not a folder".into(),
            });
        }
        let non_empty = std::fs::read_dir(out)
            .map_err(|e| SynthError::io(out, e))?
            .next()
            .is_some();
        if non_empty && !overwrite {
            return Err(SynthError::Output {
                path: out.to_path_buf(),
                message: "exists and is not empty (pass --force to overwrite)".into(),
            });
        }
        for d in dirs {
            let p = out.join(d);
            if p.is_dir() {
                std::fs::remove_dir_all(&p).map_err(|e| SynthError::io(&p, e))?;
            }
        }
        for f in files {
            let p = out.join(f);
            if p.is_file() {
                std::fs::remove_file(&p).map_err(|e| SynthError::io(&p, e))?;
            }
        }
    }
    for d in dirs {
        let p = out.join(d);
        std::fs::create_dir_all(&p).map_err(|e| SynthError::io(&p, e))?;
    }
    Ok(())
}

/// The file name of an image taken at `t`.
pub fn image_name(t: f64) -> String {
    format!("{t:.6}.png")
}

fn png_bytes(
    width: usize,
    height: usize,
    color: image::ExtendedColorType,
    bytes: &[u8],
    path: &Path,
) -> Result<Vec<u8>> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder;
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(bytes, width as u32, height as u32, color)
        .map_err(|e| SynthError::Output {
            path: path.to_path_buf(),
            message: format!("cannot encode PNG: {e}"),
        })?;
    Ok(out)
}

/// Write an 8-bit RGB PNG atomically (fast compression: noisy images compress little anyway).
pub fn save_rgb(path: &Path, img: &RgbImage) -> Result<()> {
    let b = png_bytes(
        img.width,
        img.height,
        image::ExtendedColorType::Rgb8,
        &img.data,
        path,
    )?;
    Ok(write_atomic(path, &b)?)
}

/// Write an 8-bit grey PNG atomically.
pub fn save_gray(path: &Path, img: &GrayImage) -> Result<()> {
    let b = png_bytes(
        img.width,
        img.height,
        image::ExtendedColorType::L8,
        &img.data,
        path,
    )?;
    Ok(write_atomic(path, &b)?)
}

/// Write a 16-bit depth PNG (or radiometric thermal counts) atomically.
pub fn save_depth(path: &Path, img: &DepthMmImage) -> Result<()> {
    let bytes: Vec<u8> = img.data.iter().flat_map(|d| d.to_ne_bytes()).collect();
    let b = png_bytes(
        img.width,
        img.height,
        image::ExtendedColorType::L16,
        &bytes,
        path,
    )?;
    Ok(write_atomic(path, &b)?)
}

fn write_frame(out: &Path, names: &[String; 3], f: &FrameImages) -> Result<()> {
    let [rgb, depth, thermal] = names;
    save_rgb(&out.join("rgb").join(rgb), &f.rgb)?;
    save_depth(&out.join("depth").join(depth), &f.depth)?;
    match &f.thermal {
        ThermalImage::Grey8(g) => save_gray(&out.join("thermal").join(thermal), g)?,
        ThermalImage::Counts16(c) => save_depth(&out.join("thermal").join(thermal), c)?,
    }
    save_gray(&out.join("mask").join(depth), &f.mask)?;
    save_depth(&out.join("depth_true").join(depth), &f.depth_true)?;
    save_rgb(&out.join("registered_rgb").join(depth), &f.registered_rgb)?;
    save_gray(
        &out.join("registered_rgb_valid").join(depth),
        &f.registered_rgb_valid,
    )?;
    save_gray(
        &out.join("registered_thermal").join(depth),
        &f.registered_thermal,
    )?;
    save_gray(
        &out.join("registered_thermal_valid").join(depth),
        &f.registered_thermal_valid,
    )?;
    Ok(())
}

/// What the summary keeps of a written frame.
struct WrittenFrame {
    /// Its `people.jsonl` line.
    people_line: String,
    /// Share of depth pixels on people.
    person_share: f64,
    /// Share of depth pixels with a measurement.
    valid_depth: f64,
}

/// Render frame `i` and write its images.
fn render_and_write(
    world: &World,
    agc: Option<[f64; 2]>,
    i: usize,
    out: &Path,
) -> Result<WrittenFrame> {
    let render = world.render_frame(i);
    let images = world.images_with_agc(&render, agc);
    let st = render.stamps;
    let names = [
        image_name(st.rgb),
        image_name(st.depth),
        image_name(st.thermal),
    ];
    write_frame(out, &names, &images)?;
    let people = PeopleFrame {
        frame: i,
        timestamp: st.depth,
        people: render.people.clone(),
    };
    let people_line = serde_json::to_string(&people).map_err(|e| SynthError::Output {
        path: out.join("people.jsonl"),
        message: e.to_string(),
    })?;
    let n = images.mask.data.len().max(1) as f64;
    Ok(WrittenFrame {
        people_line,
        person_share: images.mask.data.iter().filter(|v| **v > 0).count() as f64 / n,
        valid_depth: images.depth.data.iter().filter(|v| **v > 0).count() as f64 / n,
    })
}

/// Remove the images of the frames from `kept` on that were rendered before a stop, so the
/// folder holds only the frames its lists name.
fn remove_frames_after(
    out: &Path,
    world: &World,
    kept: usize,
    rendered: &[Option<WrittenFrame>],
) -> Result<()> {
    for (i, _) in rendered
        .iter()
        .enumerate()
        .skip(kept)
        .filter(|(_, f)| f.is_some())
    {
        let st = world.stamps(i);
        let (rgb, depth, thermal) = (
            image_name(st.rgb),
            image_name(st.depth),
            image_name(st.thermal),
        );
        let mut files = vec![out.join("rgb").join(rgb), out.join("thermal").join(thermal)];
        files.extend(
            IMAGE_DIRS
                .iter()
                .filter(|d| !matches!(**d, "rgb" | "thermal"))
                .map(|d| out.join(d).join(&depth)),
        );
        for file in files {
            match std::fs::remove_file(&file) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => {
                    return Err(SynthError::Output {
                        path: file,
                        message: format!("cannot remove a frame after the stop: {e}"),
                    })
                }
            }
        }
    }
    Ok(())
}

fn text(path: PathBuf, s: &str) -> Result<()> {
    Ok(write_atomic(&path, s.as_bytes())?)
}

/// The text of `truth.yaml`: the rig's calibration text plus `synth_*` keys.
pub fn truth_yaml(world: &World) -> Result<String> {
    let c = &world.config;
    let mut s = world.rig.to_yaml()?;
    if !s.ends_with('\n') {
        s.push('\n');
    }
    let _ = writeln!(
        s,
        "# synthetic ground truth: the rig above is exact; the keys below describe the rendering"
    );
    let _ = writeln!(s, "synth_preset: \"{}\"", c.preset.name());
    let _ = writeln!(s, "synth_seed: \"{}\"", c.seed);
    let _ = writeln!(s, "synth_rig: \"{}\"", c.rig.name());
    let _ = writeln!(s, "synth_scale: {:?}", c.scale);
    let _ = writeln!(s, "synth_fps: {:?}", c.timing.fps);
    let _ = writeln!(s, "synth_rgb_time_offset: {:?}", c.timing.rgb_offset);
    let _ = writeln!(
        s,
        "synth_thermal_time_offset: {:?}",
        c.timing.thermal_offset
    );
    let _ = writeln!(s, "synth_time_jitter: {:?}", c.timing.jitter);
    let _ = writeln!(s, "synth_depth_min_range: {:?}", c.depth.min_range);
    let _ = writeln!(s, "synth_depth_max_range: {:?}", c.depth.max_range);
    let _ = writeln!(s, "synth_depth_sigma0: {:?}", c.depth.sigma0);
    let _ = writeln!(
        s,
        "synth_depth_sigma_quadratic: {:?}",
        c.depth.sigma_quadratic
    );
    let _ = writeln!(
        s,
        "synth_thermal_blur_sigma_px: {:?}",
        c.thermal_blur * c.scale
    );
    let _ = writeln!(s, "synth_thermal_netd: {:?}", c.thermal_noise);
    Ok(s)
}

fn list(header: &str, rows: &[(f64, String)]) -> String {
    let mut s = format!("# {header}\n# timestamp filename\n");
    for (t, p) in rows {
        let _ = writeln!(s, "{t:.6} {p}");
    }
    s
}

/// Render and write a whole sequence to `out`. `progress` is called with the number of frames
/// done after each frame (from worker threads).
pub fn write_sequence(
    config: &SequenceConfig,
    out: &Path,
    overwrite: bool,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<SequenceSummary> {
    write_sequence_until(config, out, overwrite, progress, &|| false)
}

/// [`write_sequence`] that stops rendering once `stop` returns true: the sequence then holds
/// the frames before the first one not rendered, with their lists and ground truth, as a
/// shorter sequence would (`summary.frames` says how many; `synth.json` has
/// `"interrupted": true`). Errors: stopped before the first frame.
pub fn write_sequence_until(
    config: &SequenceConfig,
    out: &Path,
    overwrite: bool,
    progress: &(dyn Fn(usize) + Sync),
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<SequenceSummary> {
    let world = World::new(config)?;
    prepare_output(out, &IMAGE_DIRS, &TOP_FILES, overwrite)?;
    let agc =
        (config.thermal_output == crate::world::ThermalOutput::Auto8).then(|| world.agc_ranges());
    let done = AtomicUsize::new(0);
    // Frames are handed out in order (par_bridge), so a stop leaves few rendered frames beyond
    // the first one missing.
    let mut rendered: Vec<(usize, Result<Option<WrittenFrame>>)> = (0..world.len())
        .par_bridge()
        .map(|i| {
            if stop() {
                return (i, Ok(None));
            }
            let written = render_and_write(&world, agc.as_ref().map(|a| a[i]), i, out);
            progress(done.fetch_add(1, Ordering::Relaxed) + 1);
            (i, written.map(Some))
        })
        .collect();
    rendered.sort_unstable_by_key(|(i, _)| *i);
    let rendered: Vec<Option<WrittenFrame>> = rendered
        .into_iter()
        .map(|(_, r)| r)
        .collect::<Result<_>>()?;
    // Frames render out of order: a stop keeps the frames before the first one missing.
    let kept = rendered.iter().take_while(|f| f.is_some()).count();
    let interrupted = kept < world.len();
    if interrupted {
        remove_frames_after(out, &world, kept, &rendered)?;
    }
    if kept == 0 {
        return Err(SynthError::Output {
            path: out.to_path_buf(),
            message: "stopped before the first frame was rendered".into(),
        });
    }
    let per_frame: Vec<WrittenFrame> = rendered.into_iter().take(kept).flatten().collect();
    let stamps: Vec<_> = (0..kept).map(|i| world.stamps(i)).collect();
    let rows = |f: &dyn Fn(&crate::world::FrameStamps) -> f64, dir: &str| -> Vec<(f64, String)> {
        stamps
            .iter()
            .map(|s| (f(s), format!("{dir}/{}", image_name(f(s)))))
            .collect()
    };
    text(
        out.join("rgb.txt"),
        &list("colour images (synthetic)", &rows(&|s| s.rgb, "rgb")),
    )?;
    text(
        out.join("depth.txt"),
        &list(
            "depth images, 16-bit mm (synthetic)",
            &rows(&|s| s.depth, "depth"),
        ),
    )?;
    text(
        out.join("thermal.txt"),
        &list(
            "thermal images (synthetic)",
            &rows(&|s| s.thermal, "thermal"),
        ),
    )?;
    text(
        out.join("mask.txt"),
        &list(
            "true person masks in the depth frame, 255 = person",
            &rows(&|s| s.depth, "mask"),
        ),
    )?;
    let mut truth = String::from(
        "# per depth frame: timestamp mask depth_true registered_rgb registered_rgb_valid registered_thermal registered_thermal_valid\n",
    );
    for s in &stamps {
        let n = image_name(s.depth);
        let _ = write!(truth, "{:.6}", s.depth);
        for d in &IMAGE_DIRS[3..] {
            let _ = write!(truth, " {d}/{n}");
        }
        truth.push('\n');
    }
    text(out.join("truth.txt"), &truth)?;
    let traj = |f: &dyn Fn(&crate::world::FrameStamps) -> (f64, rdh_core::Pose)| {
        Trajectory::new(
            stamps
                .iter()
                .map(|s| {
                    let (timestamp, world_from_cam) = f(s);
                    StampedPose {
                        timestamp,
                        world_from_cam,
                    }
                })
                .collect(),
        )
    };
    let gt = traj(&|s| (s.depth, world.world_from_depth(s.depth)));
    write_tum(&out.join("groundtruth.txt"), &gt)?;
    write_tum(
        &out.join("groundtruth_rgb.txt"),
        &traj(&|s| (s.rgb, world.world_from_rgb(s.rgb))),
    )?;
    write_tum(
        &out.join("groundtruth_thermal.txt"),
        &traj(&|s| (s.thermal, world.world_from_thermal(s.thermal))),
    )?;
    world.rig.write(&out.join("calibration.yaml"))?;
    text(out.join("truth.yaml"), &truth_yaml(&world)?)?;
    let mut people = String::new();
    for frame in &per_frame {
        people.push_str(&frame.people_line);
        people.push('\n');
    }
    text(out.join("people.jsonl"), &people)?;
    let n = per_frame.len().max(1) as f64;
    let summary = SequenceSummary {
        frames: per_frame.len(),
        path_length: gt.path_length(),
        mean_person_share: per_frame.iter().map(|f| f.person_share).sum::<f64>() / n,
        max_person_share: per_frame.iter().map(|f| f.person_share).fold(0.0, f64::max),
        mean_valid_depth: per_frame.iter().map(|f| f.valid_depth).sum::<f64>() / n,
    };
    let (t0, q0) = pose_parts(&gt.poses[0].world_from_cam);
    let json = serde_json::json!({
        "generator": "rdhslam synth",
        "config": config,
        "thermal_polarity": config.polarity.as_str(),
        "summary": summary,
        "interrupted": interrupted,
        "first_pose": {"t": t0, "q_xyzw": q0},
    });
    let pretty = serde_json::to_string_pretty(&json).map_err(|e| SynthError::Output {
        path: out.join("synth.json"),
        message: e.to_string(),
    })?;
    text(out.join("synth.json"), &(pretty + "\n"))?;
    Ok(summary)
}
