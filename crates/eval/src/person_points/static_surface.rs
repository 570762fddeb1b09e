//! The true static surface of a synthetic sequence: its noise-free depth (`depth_true/`, listed
//! in `truth.txt`) without the true person pixels (`mask/`), back-projected with the true poses
//! (`groundtruth.txt`) into the true world.

use super::point_grid::cell_key;
use anyhow::{bail, ensure, Context, Result};
use nalgebra::Point3;
use rdh_core::sequence::{read_depth_png, read_gray_png};
use rdh_core::tum::read_tum;
use rdh_core::undistort::Undistorter;
use rdh_core::Rig;
use std::collections::HashSet;
use std::path::Path;

/// Depths used, metres (the synthetic Kinect's range).
const DEPTH_RANGE: std::ops::RangeInclusive<f64> = 0.5..=4.5;

/// Edge of the cells that keep one sample each, metres.
const SAMPLE_CELL: f64 = 0.01;

/// The true static surface of the sequence `seq` in the true world: the noise-free depth of
/// every `step`-th pixel and row (0.5–4.5 m, undistorted to the ideal pinhole camera like the
/// pipeline's images) of the frames whose timestamp `keep` accepts, person pixels left out, one
/// sample per 1 cm cell.
pub fn true_static_surface(
    seq: &Path,
    step: usize,
    keep: impl Fn(f64) -> bool,
) -> Result<Vec<Point3<f64>>> {
    ensure!(
        step >= 1,
        "static surface: the pixel step must be at least 1"
    );
    let rig_path = seq.join("calibration.yaml");
    let rig = Rig::read(&rig_path).with_context(|| format!("reading {}", rig_path.display()))?;
    let undistorter = Undistorter::new(&rig.depth)?;
    let (w, h) = (rig.depth.width, rig.depth.height);
    let gt_path = seq.join("groundtruth.txt");
    let gt = read_tum(&gt_path).with_context(|| format!("reading {}", gt_path.display()))?;
    let truth_path = seq.join("truth.txt");
    let truth_lines = std::fs::read_to_string(&truth_path).with_context(|| {
        format!(
            "{}: cannot read the list of true images (a synthetic sequence has one)",
            truth_path.display()
        )
    })?;
    let mut seen = HashSet::new();
    let mut points = Vec::new();
    for (n, line) in truth_lines.lines().enumerate() {
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        let at = || format!("{} line {}", truth_path.display(), n + 1);
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 3 {
            bail!("{}: expected `timestamp mask depth_true ...`", at());
        }
        let t: f64 = f[0]
            .parse()
            .with_context(|| format!("{}: bad timestamp `{}`", at(), f[0]))?;
        if !keep(t) {
            continue;
        }
        let pose = gt
            .poses
            .iter()
            .find(|g| (g.timestamp - t).abs() < 1e-4)
            .with_context(|| format!("{}: no pose at {t:.6} in {}", at(), gt_path.display()))?
            .world_from_cam;
        let (mask_path, depth_path) = (seq.join(f[1]), seq.join(f[2]));
        let mask = read_gray_png(&mask_path)
            .with_context(|| format!("reading {}", mask_path.display()))?;
        let depth = read_depth_png(&depth_path)
            .with_context(|| format!("reading {}", depth_path.display()))?;
        for (path, size) in [
            (&mask_path, (mask.width, mask.height)),
            (&depth_path, (depth.width, depth.height)),
        ] {
            ensure!(
                size == (w, h),
                "{}: {}x{} pixels, the depth camera of {} has {w}x{h}",
                path.display(),
                size.0,
                size.1,
                rig_path.display()
            );
        }
        let depth: Vec<f32> = depth.data.iter().map(|&d| f32::from(d) * 1e-3).collect();
        let depth = undistorter.depth(depth)?;
        let mask = undistorter.labels(mask.data)?;
        for v in (0..h).step_by(step) {
            for u in (0..w).step_by(step) {
                let i = v * w + u;
                let z = f64::from(depth[i]);
                if !DEPTH_RANGE.contains(&z) || mask[i] != 0 {
                    continue;
                }
                let p_in_cam = Point3::new(
                    (u as f64 - rig.depth.cx) / rig.depth.fx * z,
                    (v as f64 - rig.depth.cy) / rig.depth.fy * z,
                    z,
                );
                let p = pose * p_in_cam;
                if seen.insert(cell_key(&p, SAMPLE_CELL)) {
                    points.push(p);
                }
            }
        }
    }
    Ok(points)
}
