//! Re-cut a rendered sequence: its frames in another order, with blank frames between.

use rdhslam::core::sequence::{write_depth_png, write_gray_png, write_rgb_png};
use rdhslam::core::tum::{read_tum, write_tum};
use rdhslam::core::{Image, StampedPose, Trajectory};
use std::fmt::Write as _;
use std::path::Path;

/// `(timestamp, absolute path)` of a sequence list.
pub fn read_list(seq: &Path, name: &str) -> Vec<(f64, String)> {
    std::fs::read_to_string(seq.join(name))
        .unwrap()
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|l| {
            let mut f = l.split_whitespace();
            let t: f64 = f.next().unwrap().parse().unwrap();
            (t, seq.join(f.next().unwrap()).display().to_string())
        })
        .collect()
}

/// Write a sequence whose frame j shows original frame `plan[j]` (None = blank), with
/// timestamps continuing at the original frame period; returns the new depth stamps.
pub fn recut(seq: &Path, out: &Path, plan: &[Option<usize>]) -> Vec<f64> {
    std::fs::create_dir_all(out).unwrap();
    std::fs::copy(seq.join("calibration.yaml"), out.join("calibration.yaml")).unwrap();
    let depth = read_list(seq, "depth.txt");
    let dt = depth[1].0 - depth[0].0;
    let stamps: Vec<f64> = (0..plan.len())
        .map(|j| depth[0].0 + j as f64 * dt)
        .collect();
    // Blank images of each stream's size: black colour, no depth, a cold (white) thermal view.
    let size = |p: &str| {
        let (w, h) = image::image_dimensions(p).unwrap();
        (w as usize, h as usize)
    };
    let rgb = read_list(seq, "rgb.txt");
    let thermal = read_list(seq, "thermal.txt");
    let (rw, rh) = size(&rgb[0].1);
    let (dw, dh) = size(&depth[0].1);
    let (tw, th) = size(&thermal[0].1);
    let blank_rgb = out.join("blank_rgb.png");
    let blank_depth = out.join("blank_depth.png");
    let blank_thermal = out.join("blank_thermal.png");
    write_rgb_png(&blank_rgb, &Image::new(rw, rh, 3)).unwrap();
    write_depth_png(&blank_depth, &Image::new(dw, dh, 1)).unwrap();
    let mut cold = Image::new(tw, th, 1);
    cold.data.fill(255);
    write_gray_png(&blank_thermal, &cold).unwrap();
    for (name, list, blank) in [
        ("rgb.txt", &rgb, &blank_rgb),
        ("depth.txt", &depth, &blank_depth),
        ("thermal.txt", &thermal, &blank_thermal),
    ] {
        let mut text = String::new();
        for (j, source) in plan.iter().enumerate() {
            let (stamp, path) = match source {
                // Keep each stream's offset to its depth frame, so association is unchanged.
                Some(i) => (stamps[j] + list[*i].0 - depth[*i].0, list[*i].1.clone()),
                None => (stamps[j], blank.display().to_string()),
            };
            writeln!(text, "{stamp:.6} {path}").unwrap();
        }
        std::fs::write(out.join(name), text).unwrap();
    }
    let gt = read_tum(&seq.join("groundtruth.txt")).unwrap();
    let poses = plan
        .iter()
        .enumerate()
        .filter_map(|(j, s)| {
            s.map(|i| StampedPose {
                timestamp: stamps[j],
                world_from_cam: gt.poses[i].world_from_cam,
            })
        })
        .collect();
    write_tum(&out.join("groundtruth.txt"), &Trajectory::new(poses)).unwrap();
    stamps
}
