//! The dense static map (paper §3.2): coloured keyframe clouds without the people, stitched in
//! the world, filtered with PCL and stored as an OctoMap.
//!
//! **During the run** ([`DenseMapper::capture`], called for each frame the SLAM core turned into
//! a keyframe): the person mask (255; optionally dilated by `mask_dilation` pixels, with a disc,
//! in the registered depth frame; unknown pixels too when `drop_unknown`) removes its pixels, as
//! do pixels without a registered colour or without depth; the rest — every `stride`-th pixel in
//! both directions of the undistorted (ideal pinhole) depth and colour images, the images the
//! tracker saw — is back-projected, `p_in_cam = z K^-1 (u, v, 1)`, and kept in the camera frame,
//! keyed by the keyframe's timestamp, with which of its points came from unknown pixels and
//! its depth on the stride grid. Only keyframes are stored (about 1 MB each at stride 2).
//!
//! **At the end** ([`DenseMapper::build`], after `SlamSystem::finish`): every keyframe still in
//! the map is moved to the world with its *final* optimised pose (`p_in_world = world_from_cam *
//! p_in_cam`); culled keyframes are left out. Unknown points that other keyframes see through
//! are left out too (`free_space_check`, [`free_space`]): outside the thermal view that
//! is what tells a walker from a wall. Because the camera-frame clouds are kept, building
//! again with corrected poses (after a loop closure) gives the corrected map. The keyframes'
//! world points are merged as they are stitched, on a voxel grid three times finer than the
//! final one (PCL VoxelGrid, 5 mm by default), whenever the unmerged points outnumber the
//! merged ones: the copies of a surface that many keyframes saw collapse, so the stitched cloud
//! grows with the mapped surface, not with keyframes x pixels. The merged cloud goes through
//! the paper's filters, PCL's VoxelGrid (1.5 cm) and StatisticalOutlierRemoval (k = 50, 1.0
//! sigma); that cloud is `map.ply`/`map.pcd`. The ColorOcTree (1.5 cm) is filled in one of two
//! ways:
//!
//! - [`Insertion::Points`] (default, the paper's): the filtered cloud, each point a hit. The
//!   voxel grid runs first (the paper's order is the other way round): the statistical filter's
//!   cost grows with its input, and the voxel grid leaves a third of the merged points.
//! - [`Insertion::Rays`]: the statistical filter first (on the merged points, so that each
//!   survivor's keyframe is known), then the voxel grid; per keyframe, its points that survived
//!   the statistical filter
//!   (found again by walking the order-preserving filter output), thinned to one per octree voxel,
//!   inserted as a scan from the keyframe's camera centre; the free space along the rays is
//!   cleared, so voxels once occupied by a person who walked on become free.
//!
//! Assumptions: the depth is metric and registered to the colour; the SLAM world is the frame of
//! the keyframe poses; keyframe timestamps equal the captured frames' depth timestamps exactly.

pub mod cloud;
pub mod cloud_io;
pub mod free_space;
pub mod octomap;
pub mod rebuild;
pub mod worker;

pub use cloud::{statistical_outlier_filter, voxel_filter, ColoredCloud};
pub use octomap::{read_octomap_info, Aabb, OctomapBuilder, OctomapInfo, VoxelState};

use crate::pipeline::ms;
use crate::slam::Pinhole;
use anyhow::{bail, ensure, Context, Result};
use cloud_io::{write_pcd, write_ply};
use free_space::{dynamic_points, grow_drops, transform, DepthView, View, GROW_RINGS};
use rdh_core::undistort::Undistorter;
use rdh_core::{RdhFrame, Trajectory};
use rdh_mask::{PERSON, STATIC, UNKNOWN};
use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

/// How the OctoMap is filled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Insertion {
    /// Every point of the filtered cloud is a hit (the paper's; no free space).
    Points,
    /// Ray casting from each keyframe's camera centre (free space cleared).
    Rays,
}

/// Parameters of the dense stage.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DenseSettings {
    /// Keep every `stride`-th pixel along rows and columns (1 = all).
    pub stride: usize,
    /// Grow the person mask by this many pixels before removing it (0 = the mask as is).
    pub mask_dilation: usize,
    /// Also remove pixels the mask marks unknown (128, outside the thermal view).
    pub drop_unknown: bool,
    /// Drop the unknown pixels' points that other keyframes see through (people who walked on;
    /// see [`free_space`]).
    pub free_space_check: bool,
    /// Depths beyond this are not used, metres.
    pub max_depth: f64,
    /// Statistical filter: neighbours.
    pub outlier_k: usize,
    /// Statistical filter: standard-deviation multiplier.
    pub outlier_stddev: f64,
    /// Voxel filter leaf, metres.
    pub voxel_leaf: f64,
    /// OctoMap resolution, metres.
    pub octomap_resolution: f64,
    /// OctoMap insertion.
    pub insertion: Insertion,
}

impl Default for DenseSettings {
    fn default() -> Self {
        DenseSettings {
            stride: 2,
            mask_dilation: 3,
            drop_unknown: false,
            free_space_check: true,
            max_depth: 8.0,
            outlier_k: 50,
            outlier_stddev: 1.0,
            voxel_leaf: 0.015,
            octomap_resolution: 0.015,
            insertion: Insertion::Points,
        }
    }
}

/// Counts and times of the dense stage, for run.json.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct DenseStats {
    /// Keyframes captured during the run.
    pub keyframes_captured: usize,
    /// Captured keyframes still in the map at the end (their clouds are in the map).
    pub keyframes_used: usize,
    /// Keyframes of the final trajectory with no captured cloud (should be 0).
    pub keyframes_missing: usize,
    /// Points captured from unknown pixels (outside the thermal view), in the keyframes used.
    pub points_unknown: usize,
    /// Of them, the points the free-space check dropped (seen through by other keyframes).
    pub points_free_space_dropped: usize,
    /// The free-space check, ms.
    pub ms_free_space: f64,
    /// Points of the stitched keyframe clouds.
    pub points_stitched: usize,
    /// After merging them on the fine grid as they come (point insertion; with ray insertion
    /// the stitched points, unmerged).
    pub points_merged: usize,
    /// After the statistical outlier filter (point insertion: of the voxel grid's points;
    /// ray insertion: of the merged points).
    pub points_statistical: usize,
    /// After the voxel filter (point insertion: of the merged points; ray insertion: of the
    /// statistical filter's survivors).
    pub points_voxel: usize,
    /// Points of the written cloud (map.ply, map.pcd): the last filter's output.
    pub points_map: usize,
    /// Points inserted into the OctoMap (rays: after per-keyframe thinning).
    pub points_octomap: usize,
    /// Occupied OctoMap leaves.
    pub octomap_occupied_leaves: u64,
    /// Free OctoMap leaves.
    pub octomap_free_leaves: u64,
    /// Occupied finest-resolution voxels.
    pub octomap_occupied_voxels: u64,
    /// Capturing keyframe clouds during the run, ms in all.
    pub ms_capture: f64,
    /// Moving the clouds to the world and stitching, ms.
    pub ms_stitch: f64,
    /// Statistical outlier filter, ms.
    pub ms_statistical: f64,
    /// Voxel filter, ms.
    pub ms_voxel: f64,
    /// OctoMap insertion, ms.
    pub ms_octomap: f64,
    /// Files written.
    pub files: Vec<FileStat>,
}

/// One written map file.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FileStat {
    /// File name in the output folder.
    pub name: String,
    /// Size, bytes.
    pub bytes: u64,
    /// Time to write it, ms.
    pub ms_write: f64,
}

/// The finished map.
pub struct DenseMap {
    /// The filtered cloud (statistical, then voxel), world frame.
    pub cloud: ColoredCloud,
    /// The ColorOcTree.
    pub octree: OctomapBuilder,
    /// Counts and times.
    pub stats: DenseStats,
    /// The settings used.
    pub settings: DenseSettings,
}

impl std::fmt::Debug for DenseMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DenseMap")
            .field("points", &self.cloud.len())
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// One captured keyframe.
#[derive(Debug)]
struct Captured {
    /// Its points in its camera frame.
    cloud: ColoredCloud,
    /// Per point, whether its pixel was unknown (outside the thermal view).
    unknown: Vec<bool>,
    /// Its depth on the stride grid (empty without the free-space check).
    depth: DepthView,
    /// Per point, its sample index on that grid.
    samples: Vec<u32>,
}

/// Collects keyframe clouds during a run and builds the map at its end.
#[derive(Debug)]
pub struct DenseMapper {
    settings: DenseSettings,
    camera: Pinhole,
    width: usize,
    height: usize,
    /// Captured keyframes by the bits of their timestamp.
    clouds: HashMap<u64, Captured>,
    ms_capture: f64,
}

impl DenseMapper {
    /// A mapper for the ideal pinhole `camera` of `width` x `height` pixels.
    pub fn new(
        settings: DenseSettings,
        camera: Pinhole,
        width: usize,
        height: usize,
    ) -> Result<Self> {
        ensure!(settings.stride >= 1, "dense stride must be at least 1");
        ensure!(
            settings.voxel_leaf.is_finite() && settings.voxel_leaf > 0.0,
            "voxel leaf must be finite and > 0 (got {})",
            settings.voxel_leaf
        );
        ensure!(
            settings.octomap_resolution.is_finite() && settings.octomap_resolution > 0.0,
            "OctoMap resolution must be finite and > 0 (got {})",
            settings.octomap_resolution
        );
        ensure!(settings.max_depth > 0.0, "max depth must be > 0");
        Ok(DenseMapper {
            settings,
            camera,
            width,
            height,
            clouds: HashMap::new(),
            ms_capture: 0.0,
        })
    }

    /// Keyframes captured so far.
    pub fn captured(&self) -> usize {
        self.clouds.len()
    }

    /// Store the cloud of keyframe `timestamp`: `rdh` is the registered (distorted) frame,
    /// `person` its mask (255 person, 128 unknown, 0 static; `None` = no mask), `depth` the
    /// undistorted depth in metres the tracker saw.
    pub fn capture(
        &mut self,
        timestamp: f64,
        rdh: &RdhFrame,
        person: Option<&[u8]>,
        depth: &[f32],
        undistorter: &Undistorter,
    ) -> Result<()> {
        let t = Instant::now();
        let (w, h) = (self.width, self.height);
        ensure!(
            depth.len() == w * h && rdh.rgb.data.len() == 3 * w * h,
            "dense capture: images are not {w}x{h}"
        );
        let rgb = undistorter.rgb(rdh.rgb.data.clone())?;
        let rgb_valid = undistorter.labels(rdh.rgb_valid.data.clone())?;
        let unknown = match person {
            Some(mask) => Some(undistorter.labels(mask.to_vec())?),
            None => None,
        };
        let blocked = match person {
            None => None,
            Some(mask) => {
                let unknown = self.settings.drop_unknown;
                let people: Vec<u8> = mask
                    .iter()
                    .map(|&m| {
                        if m == PERSON || (unknown && m == UNKNOWN) {
                            PERSON
                        } else {
                            STATIC
                        }
                    })
                    .collect();
                let people = dilate(people, w, h, self.settings.mask_dilation)?;
                Some(undistorter.labels(people)?)
            }
        };
        let s = self.settings.stride;
        let cam = self.camera;
        let max_depth = self.settings.max_depth as f32;
        let mut cloud = ColoredCloud::with_capacity((w / s + 1) * (h / s + 1));
        let mut unknown_points = Vec::with_capacity(cloud.xyz.capacity());
        let mut samples = Vec::with_capacity(cloud.xyz.capacity());
        for v in (0..h).step_by(s) {
            for u in (0..w).step_by(s) {
                let i = v * w + u;
                let z = depth[i];
                if !(z > 0.0 && z <= max_depth) || rgb_valid[i] != 255 {
                    continue;
                }
                if blocked.as_ref().is_some_and(|b| b[i] != 0) {
                    continue;
                }
                let x = ((u as f64 - cam.cx) / cam.fx) as f32 * z;
                let y = ((v as f64 - cam.cy) / cam.fy) as f32 * z;
                cloud.push([x, y, z], [rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]]);
                unknown_points.push(unknown.as_ref().is_some_and(|m| m[i] == UNKNOWN));
                samples.push(((v / s) * w.div_ceil(s) + u / s) as u32);
            }
        }
        let depth = if self.settings.free_space_check && person.is_some() {
            DepthView::decimate(depth, w, h, s, max_depth)
        } else {
            DepthView::default()
        };
        let captured = Captured {
            cloud,
            unknown: unknown_points,
            depth,
            samples,
        };
        if self.clouds.insert(timestamp.to_bits(), captured).is_some() {
            bail!("dense capture: keyframe timestamp {timestamp} captured twice");
        }
        self.ms_capture += ms(t);
        Ok(())
    }

    /// Per keyframe of `used` (in keyframe order), which of its points the free-space check
    /// drops (all `false` without the check).
    fn free_space_drops(&self, used: &[(&rdh_core::StampedPose, &Captured)]) -> Vec<Vec<bool>> {
        if !self.settings.free_space_check {
            return used
                .iter()
                .map(|(_, c)| vec![false; c.cloud.len()])
                .collect();
        }
        let views: Vec<View<'_>> = used
            .iter()
            .map(|(k, c)| View {
                world_from_cam: &k.world_from_cam,
                depth: &c.depth,
            })
            .collect();
        used.iter()
            .enumerate()
            .map(|(j, (_, c))| {
                let mut drop = dynamic_points(&views, j, &self.camera, &c.cloud.xyz, &c.unknown);
                let grid = (c.depth.width, c.depth.height);
                grow_drops(
                    &mut drop,
                    &c.samples,
                    &c.unknown,
                    &c.cloud.xyz,
                    grid,
                    GROW_RINGS,
                );
                drop
            })
            .collect()
    }

    /// Build the map from the final keyframe poses (see the module doc).
    pub fn build(&self, keyframes: &Trajectory) -> Result<DenseMap> {
        let set = &self.settings;
        let mut stats = DenseStats {
            keyframes_captured: self.clouds.len(),
            ms_capture: self.ms_capture,
            ..DenseStats::default()
        };
        let used: Vec<(&rdh_core::StampedPose, &Captured)> = keyframes
            .poses
            .iter()
            .filter_map(|k| Some((k, self.clouds.get(&k.timestamp.to_bits())?)))
            .collect();
        stats.keyframes_used = used.len();
        stats.keyframes_missing = keyframes.len() - used.len();
        stats.points_unknown = used
            .iter()
            .map(|(_, c)| c.unknown.iter().filter(|&&u| u).count())
            .sum();
        let t = Instant::now();
        let dropped = self.free_space_drops(&used);
        stats.points_free_space_dropped = dropped
            .iter()
            .map(|d| d.iter().filter(|&&x| x).count())
            .sum();
        stats.ms_free_space = ms(t);
        // Stitch; `spans[j]` = (first point, end, camera centre) of keyframe j. Ray insertion
        // needs every keyframe's own points, so only point insertion merges as it goes.
        let t = Instant::now();
        let (stitched, spans) = match set.insertion {
            Insertion::Points => {
                let (merged, total) =
                    stitch_merged(&used, &dropped, set.voxel_leaf / MERGE_FINENESS)?;
                stats.points_stitched = total;
                (merged, Vec::new())
            }
            Insertion::Rays => {
                let (stitched, spans) = stitch_all(&used, &dropped);
                stats.points_stitched = stitched.len();
                (stitched, spans)
            }
        };
        stats.points_merged = stitched.len();
        stats.ms_stitch = ms(t);

        // Point insertion runs the voxel grid first: the statistical filter then works on a
        // few points per voxel rather than on every merged point (a third of them), and its
        // survivors are the map. Ray insertion makes each keyframe's survivors a scan from its
        // camera centre, and which keyframe a point came from is known only among the stitched
        // points, so there the (order-preserving) statistical filter comes first.
        let (cloud, survivors) = match set.insertion {
            Insertion::Points => {
                let t = Instant::now();
                let voxel = voxel_filter(&stitched, set.voxel_leaf).context("voxel filter")?;
                stats.points_voxel = voxel.len();
                stats.ms_voxel = ms(t);
                let t = Instant::now();
                let cloud = outlier_filtered(&voxel, set)?;
                stats.points_statistical = cloud.len();
                stats.ms_statistical = ms(t);
                (cloud, None)
            }
            Insertion::Rays => {
                let t = Instant::now();
                let statistical = outlier_filtered(&stitched, set)?;
                stats.points_statistical = statistical.len();
                stats.ms_statistical = ms(t);
                let t = Instant::now();
                let cloud = voxel_filter(&statistical, set.voxel_leaf).context("voxel filter")?;
                stats.points_voxel = cloud.len();
                stats.ms_voxel = ms(t);
                (cloud, Some(statistical))
            }
        };
        stats.points_map = cloud.len();

        let t = Instant::now();
        let mut octree = OctomapBuilder::new(set.octomap_resolution)?;
        match &survivors {
            None => {
                octree.insert_points(&cloud)?;
                stats.points_octomap = cloud.len();
            }
            Some(statistical) => {
                let owner = survivor_owners(&stitched, statistical, &spans)?;
                let mut per_kf: Vec<ColoredCloud> = vec![ColoredCloud::new(); spans.len()];
                for ((p, c), &k) in statistical.xyz.iter().zip(&statistical.rgb).zip(&owner) {
                    per_kf[k].push(*p, *c);
                }
                for (scan, &(_, _, origin)) in per_kf.iter().zip(&spans) {
                    if scan.is_empty() {
                        continue;
                    }
                    let thin = voxel_filter(scan, set.octomap_resolution)?;
                    stats.points_octomap += thin.len();
                    octree.insert_scan(&thin, origin, None)?;
                }
            }
        }
        let info: OctomapInfo = octree.info()?;
        stats.octomap_occupied_leaves = info.occupied_leaves;
        stats.octomap_free_leaves = info.free_leaves;
        stats.octomap_occupied_voxels = info.occupied_voxels;
        stats.ms_octomap = ms(t);
        Ok(DenseMap {
            cloud,
            octree,
            stats,
            settings: set.clone(),
        })
    }
}

/// PCL's statistical outlier filter with the settings' k and sigma (a copy for a cloud of at
/// most k points, which has no k neighbours).
fn outlier_filtered(cloud: &ColoredCloud, set: &DenseSettings) -> Result<ColoredCloud> {
    if cloud.len() > set.outlier_k {
        statistical_outlier_filter(cloud, set.outlier_k, set.outlier_stddev)
            .context("statistical outlier filter")
    } else {
        Ok(cloud.clone())
    }
}

/// The merge grid is this many times finer than the final voxel leaf: fine enough that one
/// keyframe's stride grid keeps its density (a stride-2 pixel at 1 m spans about 5 mm), coarse
/// enough that the copies of a surface seen again by later keyframes collapse into one point.
const MERGE_FINENESS: f64 = 3.0;
/// Points gathered before the first merge, and the least number between two merges.
const MERGE_MIN_POINTS: usize = 1_000_000;

/// The keyframes' kept points moved to the world, merged on a voxel grid of `leaf` as they come
/// (a merge whenever the unmerged points outnumber the merged ones), so memory and time follow
/// the mapped surface rather than the number of keyframes; also the number of points stitched.
fn stitch_merged(
    used: &[(&rdh_core::StampedPose, &Captured)],
    dropped: &[Vec<bool>],
    leaf: f64,
) -> Result<(ColoredCloud, usize)> {
    let mut merged = ColoredCloud::new();
    let mut merged_len = 0;
    let mut total = 0;
    for (j, (kf, captured)) in used.iter().enumerate() {
        let m = kf.world_from_cam.to_homogeneous().cast::<f32>();
        for (i, (p, c)) in captured
            .cloud
            .xyz
            .iter()
            .zip(&captured.cloud.rgb)
            .enumerate()
        {
            if !dropped[j][i] {
                merged.push(transform(&m, p), *c);
                total += 1;
            }
        }
        let pending = merged.len() - merged_len;
        if pending >= MERGE_MIN_POINTS && pending >= merged_len {
            merged = voxel_filter(&merged, leaf).context("merging keyframe clouds")?;
            merged_len = merged.len();
        }
    }
    if merged.len() > merged_len {
        merged = voxel_filter(&merged, leaf).context("merging keyframe clouds")?;
    }
    Ok((merged, total))
}

/// Every keyframe's kept points moved to the world, one after another, with each keyframe's
/// span (first point, end, camera centre).
fn stitch_all(
    used: &[(&rdh_core::StampedPose, &Captured)],
    dropped: &[Vec<bool>],
) -> (ColoredCloud, Vec<(usize, usize, [f64; 3])>) {
    let total: usize = used
        .iter()
        .zip(dropped)
        .map(|((_, c), d)| c.cloud.len() - d.iter().filter(|&&x| x).count())
        .sum();
    let mut stitched = ColoredCloud::with_capacity(total);
    let mut spans = Vec::with_capacity(used.len());
    for (j, (kf, captured)) in used.iter().enumerate() {
        let cloud = &captured.cloud;
        let start = stitched.len();
        let m = kf.world_from_cam.to_homogeneous().cast::<f32>();
        let keep = cloud
            .xyz
            .iter()
            .zip(&cloud.rgb)
            .enumerate()
            .filter(|(i, _)| !dropped[j][*i])
            .map(|(_, pc)| pc);
        for (p, c) in keep {
            stitched.push(transform(&m, p), *c);
        }
        let o = kf.world_from_cam.translation.vector;
        spans.push((start, stitched.len(), [o.x, o.y, o.z]));
    }
    (stitched, spans)
}

/// For each point of `kept` (an order-preserving subset of `all`), the index of the span of
/// `all` it came from.
fn survivor_owners(
    all: &ColoredCloud,
    kept: &ColoredCloud,
    spans: &[(usize, usize, [f64; 3])],
) -> Result<Vec<usize>> {
    let mut owner = Vec::with_capacity(kept.len());
    let mut i = 0;
    let mut span = 0;
    for (p, c) in kept.xyz.iter().zip(&kept.rgb) {
        while i < all.len()
            && (all.xyz[i].map(f32::to_bits) != p.map(f32::to_bits) || all.rgb[i] != *c)
        {
            i += 1;
        }
        ensure!(
            i < all.len(),
            "internal: filtered point not found in the input order"
        );
        while span + 1 < spans.len() && i >= spans[span].1 {
            span += 1;
        }
        owner.push(span);
        i += 1;
    }
    Ok(owner)
}

/// Dilate a 0/255 mask with a disc of radius `radius` pixels.
fn dilate(mask: Vec<u8>, w: usize, h: usize, radius: usize) -> Result<Vec<u8>> {
    use opencv::core::{Mat, Point, Size, BORDER_CONSTANT};
    use opencv::imgproc::{
        get_structuring_element, morphology_default_border_value, MORPH_ELLIPSE,
    };
    if radius == 0 {
        return Ok(mask);
    }
    let src = rdh_core::Image::from_vec(w, h, 1, mask)?.to_mat()?;
    let r = radius as i32;
    let kernel = get_structuring_element(
        MORPH_ELLIPSE,
        Size::new(2 * r + 1, 2 * r + 1),
        Point::new(-1, -1),
    )
    .context("cv::getStructuringElement")?;
    let mut dst = Mat::default();
    opencv::imgproc::dilate(
        &src,
        &mut dst,
        &kernel,
        Point::new(-1, -1),
        1,
        BORDER_CONSTANT,
        morphology_default_border_value().context("border value")?,
    )
    .context("cv::dilate")?;
    Ok(rdh_core::Image::<u8>::from_mat(&dst)?.data)
}

/// Write `map.ply`, `map.pcd`, `map.ot` and `map.bt` into `out`, recording sizes and times.
pub fn write_map(out: &Path, map: &mut DenseMap) -> Result<()> {
    let mut files = Vec::new();
    let mut record = |name: &str, t: Instant| -> Result<()> {
        let ms_write = ms(t);
        let path = out.join(name);
        let bytes = std::fs::metadata(&path)
            .with_context(|| format!("{}: written but not found", path.display()))?
            .len();
        files.push(FileStat {
            name: name.to_owned(),
            bytes,
            ms_write,
        });
        Ok(())
    };
    let t = Instant::now();
    write_ply(&out.join("map.ply"), &map.cloud)?;
    record("map.ply", t)?;
    let t = Instant::now();
    write_pcd(&out.join("map.pcd"), &map.cloud)?;
    record("map.pcd", t)?;
    let t = Instant::now();
    map.octree.write_ot(&out.join("map.ot"))?;
    record("map.ot", t)?;
    let t = Instant::now();
    map.octree.write_bt(&out.join("map.bt"))?;
    record("map.bt", t)?;
    map.stats.files = files;
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn dilation_grows_a_pixel_into_a_disc() {
        let (w, h) = (21, 21);
        let mut m = vec![0u8; w * h];
        m[10 * w + 10] = 255;
        let d = dilate(m, w, h, 3).unwrap();
        assert_eq!(d[10 * w + 13], 255);
        assert_eq!(d[13 * w + 10], 255);
        assert_eq!(d[10 * w + 14], 0);
        assert_eq!(d[13 * w + 13], 0, "a disc, not a square");
    }

    #[test]
    fn survivors_are_traced_to_their_keyframe() {
        let mut all = ColoredCloud::new();
        for i in 0..6 {
            all.push([i as f32, 0.0, 0.0], [0, 0, 0]);
        }
        let mut kept = ColoredCloud::new();
        for i in [0, 2, 3, 5] {
            kept.push([i as f32, 0.0, 0.0], [0, 0, 0]);
        }
        let spans = [(0, 3, [0.0; 3]), (3, 3, [0.0; 3]), (3, 6, [0.0; 3])];
        assert_eq!(
            survivor_owners(&all, &kept, &spans).unwrap(),
            vec![0, 0, 2, 2]
        );
    }
}
