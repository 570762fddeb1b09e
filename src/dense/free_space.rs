//! The free-space check of the dense map's unknown points: a point captured outside the thermal
//! view (mask 128, where no thermal image says whether it is a person) is dropped when other
//! keyframes look *through* it, i.e. see a surface clearly behind it along the same ray.
//!
//! A static surface is where every keyframe that looks at it sees it (or something in front of
//! it). A walking person's surface is there only while the person is: a keyframe taken a moment
//! later sees the wall behind. So each unknown point is projected into keyframes before and
//! after its own, spaced 1, 2, 4, ... keyframes away ([`VIEW_OFFSETS`], so both a quick walker
//! and a slow one are gone in some of them), and each view votes:
//!
//! - **violation**: even the nearest depth of the view's 3x3 window around the projection is
//!   beyond the point by more than the tolerance (`tol_abs + tol_rel · z`): the view sees
//!   through the point;
//! - **support**: the window holds a depth within the tolerance of the point's;
//! - no vote: the point falls outside the view, the window has no depth, or everything in it
//!   is nearer (the point is occluded there, which says nothing).
//!
//! A point with at least [`MIN_VIOLATIONS`] violations and at least half as many violations as
//! supports is dropped. The 3x3 window (on the capture's stride grid) keeps depth edges from
//! voting against static points when the poses or the depth are a little off.

use crate::slam::Pinhole;
use nalgebra::{Isometry3, Matrix4};

/// Keyframe offsets (before and after) of the views that vote on a keyframe's unknown points.
pub const VIEW_OFFSETS: [usize; 6] = [1, 2, 4, 8, 16, 32];

/// Violations a point needs before it can be dropped.
pub const MIN_VIOLATIONS: usize = 2;

/// Absolute depth tolerance of a vote, metres.
pub const TOL_ABS: f32 = 0.04;

/// Depth-proportional tolerance of a vote, metres per metre.
pub const TOL_REL: f32 = 0.02;

/// `p` moved by the homogeneous transform `m` (f32: clouds are f32).
pub fn transform(m: &Matrix4<f32>, p: &[f32; 3]) -> [f32; 3] {
    let row = |r: usize| m[(r, 0)] * p[0] + m[(r, 1)] * p[1] + m[(r, 2)] * p[2] + m[(r, 3)];
    [row(0), row(1), row(2)]
}

/// One keyframe's depth on the capture's stride grid: pixel `(u, v)` of the full image is
/// sample `(u / stride, v / stride)`; 0 = no depth.
#[derive(Clone, Debug, Default)]
pub struct DepthView {
    /// Samples per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Full-image pixels per sample.
    pub stride: usize,
    /// Depths, metres, row-major.
    pub depth: Vec<f32>,
}

impl DepthView {
    /// Every `stride`-th pixel of every `stride`-th row of the `w` x `h` depth image `depth`
    /// (the samples the dense capture back-projects); depths beyond `max_depth` count as none.
    pub fn decimate(depth: &[f32], w: usize, h: usize, stride: usize, max_depth: f32) -> Self {
        let stride = stride.max(1);
        let (sw, sh) = (w.div_ceil(stride), h.div_ceil(stride));
        let mut out = Vec::with_capacity(sw * sh);
        for v in (0..h).step_by(stride) {
            for u in (0..w).step_by(stride) {
                let z = depth.get(v * w + u).copied().unwrap_or(0.0);
                out.push(if z > 0.0 && z <= max_depth { z } else { 0.0 });
            }
        }
        DepthView {
            width: sw,
            height: sh,
            stride,
            depth: out,
        }
    }

    /// The nearest and farthest depth of the 3x3 samples around sample `(su, sv)`, `None`
    /// when none has depth.
    fn window(&self, su: usize, sv: usize) -> Option<(f32, f32)> {
        let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
        for y in sv.saturating_sub(1)..(sv + 2).min(self.height) {
            let row = &self.depth[y * self.width..(y + 1) * self.width];
            for &z in &row[su.saturating_sub(1)..(su + 2).min(self.width)] {
                if z > 0.0 {
                    lo = lo.min(z);
                    hi = hi.max(z);
                }
            }
        }
        (hi > 0.0).then_some((lo, hi))
    }
}

/// One keyframe as the check sees it: its final pose and its depth.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    /// Camera to world.
    pub world_from_cam: &'a Isometry3<f64>,
    /// Its depth on the stride grid.
    pub depth: &'a DepthView,
}

/// What one view says of one point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Vote {
    /// The view sees a surface at the point.
    Support,
    /// The view sees through the point.
    Violation,
    /// Outside the view, no depth there, or occluded.
    Abstain,
}

/// The vote of `view` (camera `cam`, full-image intrinsics) on the point `p_in_view` (already
/// in the view's camera frame).
pub fn vote(view: &DepthView, cam: &Pinhole, p_in_view: [f32; 3]) -> Vote {
    let [x, y, z] = p_in_view;
    if z <= 1e-3 {
        return Vote::Abstain;
    }
    let s = view.stride as f32;
    let su = ((cam.fx as f32 * x / z + cam.cx as f32) / s).round();
    let sv = ((cam.fy as f32 * y / z + cam.cy as f32) / s).round();
    if !(su >= 0.0 && sv >= 0.0 && su < view.width as f32 && sv < view.height as f32) {
        return Vote::Abstain;
    }
    let Some((nearest, farthest)) = view.window(su as usize, sv as usize) else {
        return Vote::Abstain;
    };
    let tol = TOL_ABS + TOL_REL * z;
    if nearest > z + tol {
        Vote::Violation
    } else if farthest >= z - tol {
        Vote::Support
    } else {
        Vote::Abstain
    }
}

/// Whether a point with these votes is dropped.
pub fn is_dynamic(supports: usize, violations: usize) -> bool {
    violations >= MIN_VIOLATIONS && 2 * violations >= supports
}

/// For keyframe `k` of `views` (in keyframe order), which of its camera-frame points
/// `points` (those flagged in `unknown`) other keyframes see through: `true` = drop.
pub fn dynamic_points(
    views: &[View<'_>],
    k: usize,
    cam: &Pinhole,
    points: &[[f32; 3]],
    unknown: &[bool],
) -> Vec<bool> {
    let mut drop = vec![false; points.len()];
    if !unknown.iter().any(|&u| u) {
        return drop;
    }
    // Keyframe k's camera to each voting view's camera.
    let others: Vec<(Matrix4<f32>, &DepthView)> = VIEW_OFFSETS
        .iter()
        .flat_map(|&o| [k.checked_sub(o), Some(k + o)])
        .flatten()
        .filter_map(|j| views.get(j))
        .map(|v| {
            let m = v.world_from_cam.inverse() * views[k].world_from_cam;
            (m.to_homogeneous().cast::<f32>(), v.depth)
        })
        .collect();
    for ((p, d), _) in points
        .iter()
        .zip(drop.iter_mut())
        .zip(unknown)
        .filter(|(_, &u)| u)
    {
        let (mut supports, mut violations) = (0, 0);
        for (m, depth) in &others {
            match vote(depth, cam, transform(m, p)) {
                Vote::Support => supports += 1,
                Vote::Violation => violations += 1,
                Vote::Abstain => {}
            }
        }
        *d = is_dynamic(supports, violations);
    }
    drop
}

/// Neighbours of a dropped point closer in depth than this (metres) go with it.
pub const GROW_TOL: f32 = 0.10;

/// How far (samples on the stride grid) drops grow from the points the views dropped.
pub const GROW_RINGS: usize = 64;

/// A dropped point seeds growth only with at least this many dropped neighbours (of 8): a
/// walker gives patches of them, a stray flying pixel at a depth edge gives one.
pub const GROW_SEED_NEIGHBOURS: usize = 3;

/// Drops grow only to depths within this of the dropped point they grew from (metres): about
/// a body's depth, so a walker's drops do not run along a floor or wall they touch.
pub const GROW_DEPTH_BAND: f32 = 0.4;

/// Grow `drop` along connected depth on the stride grid (`width` x `height` samples), up to
/// `rings` samples from a seed (a dropped point with [`GROW_SEED_NEIGHBOURS`] dropped
/// neighbours): an unknown point next to a dropped one, at a depth within [`GROW_TOL`] of it
/// and within [`GROW_DEPTH_BAND`] of the seed, is dropped too. A walker's rims (mixed depths
/// along the silhouette) and the parts no view happened to see through then go with the body,
/// as the thermal mask grows a person along depth. `samples[i]` is point `i`'s sample index
/// and `points[i]` the point in its camera frame (its depth is `z`).
pub fn grow_drops(
    drop: &mut [bool],
    samples: &[u32],
    unknown: &[bool],
    points: &[[f32; 3]],
    (width, height): (usize, usize),
    rings: usize,
) {
    if !drop.contains(&true) || width == 0 {
        return;
    }
    let z = |i: usize| points[i][2];
    let mut at = vec![u32::MAX; width * height];
    for (i, &s) in samples.iter().enumerate() {
        if let Some(a) = at.get_mut(s as usize) {
            *a = i as u32;
        }
    }
    // The points of the 8-neighbourhood of point i.
    let neighbours = |i: usize| {
        let s = samples[i] as usize;
        let (su, sv) = (s % width, s / width);
        let at = &at;
        (sv.saturating_sub(1)..(sv + 2).min(height))
            .flat_map(move |y| (su.saturating_sub(1)..(su + 2).min(width)).map(move |x| (x, y)))
            .filter(move |&(x, y)| (x, y) != (su, sv))
            .map(move |(x, y)| at[y * width + x])
            .filter(|&j| j != u32::MAX)
            .map(|j| j as usize)
    };
    // (point, rings from its seed, the seed's depth)
    let mut queue: std::collections::VecDeque<(usize, usize, f32)> = (0..drop.len())
        .filter(|&i| drop[i] && neighbours(i).filter(|&j| drop[j]).count() >= GROW_SEED_NEIGHBOURS)
        .map(|i| (i, 0, z(i)))
        .collect();
    while let Some((i, ring, seed_z)) = queue.pop_front() {
        if ring >= rings {
            continue;
        }
        for j in neighbours(i) {
            let connected = (z(j) - z(i)).abs() < GROW_TOL;
            if !drop[j] && unknown[j] && connected && (z(j) - seed_z).abs() < GROW_DEPTH_BAND {
                drop[j] = true;
                queue.push_back((j, ring + 1, seed_z));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use nalgebra::Vector3;

    const CAM: Pinhole = Pinhole {
        fx: 100.0,
        fy: 100.0,
        cx: 50.0,
        cy: 40.0,
    };

    /// A 100x80 view of a wall at `wall` metres, with an object at `near` metres over the
    /// columns `cols` when given.
    fn wall_view(wall: f32, near: Option<(f32, std::ops::Range<usize>)>) -> DepthView {
        let (w, h) = (100, 80);
        let mut depth = vec![wall; w * h];
        if let Some((z, cols)) = near {
            for v in 0..h {
                for u in cols.clone() {
                    depth[v * w + u] = z;
                }
            }
        }
        DepthView::decimate(&depth, w, h, 2, 8.0)
    }

    #[test]
    fn a_view_through_the_point_violates_and_a_view_of_it_supports() {
        let wall = wall_view(3.0, None);
        // On the optical axis: the wall at 3 m is behind a point at 1.5 m, at one at 3 m.
        assert_eq!(vote(&wall, &CAM, [0.0, 0.0, 1.5]), Vote::Violation);
        assert_eq!(vote(&wall, &CAM, [0.0, 0.0, 3.05]), Vote::Support);
        // Behind the wall: occluded, no vote; outside the image: no vote.
        assert_eq!(vote(&wall, &CAM, [0.0, 0.0, 4.0]), Vote::Abstain);
        assert_eq!(vote(&wall, &CAM, [5.0, 0.0, 1.0]), Vote::Abstain);
        assert_eq!(vote(&wall, &CAM, [0.0, 0.0, -1.0]), Vote::Abstain);
        // Next to a depth edge (an object at 1 m over columns 48..100): the window sees the
        // near object, so a point at 3 m just beside it does not violate.
        let edge = wall_view(3.0, Some((1.0, 48..100)));
        assert_eq!(vote(&edge, &CAM, [-0.03, 0.0, 1.0]), Vote::Support);
        assert_eq!(vote(&edge, &CAM, [-0.06, 0.0, 3.0]), Vote::Support);
        let empty = DepthView::decimate(&[0.0; 100 * 80], 100, 80, 2, 8.0);
        assert_eq!(vote(&empty, &CAM, [0.0, 0.0, 1.5]), Vote::Abstain);
    }

    /// Views of `depths`, all from the camera at `pose`.
    fn views_at<'a>(pose: &'a Isometry3<f64>, depths: &'a [DepthView]) -> Vec<View<'a>> {
        depths
            .iter()
            .map(|d| View {
                world_from_cam: pose,
                depth: d,
            })
            .collect()
    }

    /// Points on the optical axis at depths `z` (all `grow_drops` reads of them).
    fn at_depths(z: &[f32]) -> Vec<[f32; 3]> {
        z.iter().map(|&z| [0.0, 0.0, z]).collect()
    }

    #[test]
    fn a_walker_is_dropped_and_the_wall_behind_kept() {
        // Seven keyframes of a still camera looking at a wall at 3 m; a person at 1.5 m stands
        // over columns 40..60 in keyframe 3 only (walked in, walked on).
        let pose = Isometry3::translation(0.0, 0.0, 0.0);
        let depths: Vec<DepthView> = (0..7)
            .map(|k| wall_view(3.0, (k == 3).then_some((1.5, 40..60))))
            .collect();
        let views = views_at(&pose, &depths);
        // Keyframe 3's points: one on the person, one on the wall beside it, one on the person
        // that the mask already knew (not unknown, so not judged).
        let points = [[0.0, 0.0, 1.5], [-0.6, 0.0, 3.0], [0.01, 0.0, 1.5]];
        let unknown = [true, true, false];
        let drop = dynamic_points(&views, 3, &CAM, &points, &unknown);
        assert_eq!(drop, vec![true, false, false]);
        // A person who never moves is there in every view: kept (nothing contradicts it).
        let still: Vec<DepthView> = (0..7)
            .map(|_| wall_view(3.0, Some((1.5, 40..60))))
            .collect();
        let views = views_at(&pose, &still);
        assert_eq!(
            dynamic_points(&views, 3, &CAM, &points, &unknown),
            vec![false; 3]
        );
    }

    #[test]
    fn views_are_moved_into_the_voting_camera() {
        // The voting keyframe is 30 cm to the side: the point straight ahead of keyframe 0 at
        // 1.5 m is 30 cm to its left, where it sees the wall at 3 m behind the point.
        let here = Isometry3::translation(0.0, 0.0, 0.0);
        let side = Isometry3::translation(0.3, 0.0, 0.0);
        let wall = wall_view(3.0, None);
        let views = [
            View {
                world_from_cam: &here,
                depth: &wall,
            },
            View {
                world_from_cam: &side,
                depth: &wall,
            },
        ];
        let p_in_side = side.inverse() * here * nalgebra::Point3::new(0.0, 0.0, 1.5);
        assert!((p_in_side.coords - Vector3::new(-0.3, 0.0, 1.5)).norm() < 1e-12);
        let p = [p_in_side.x as f32, p_in_side.y as f32, p_in_side.z as f32];
        assert_eq!(vote(&wall, &CAM, p), Vote::Violation);
        // One violation is not enough to drop a point.
        assert_eq!(
            dynamic_points(&views, 0, &CAM, &[[0.0, 0.0, 1.5]], &[true]),
            vec![false]
        );
        assert!(is_dynamic(2, 2) && is_dynamic(4, 2) && !is_dynamic(5, 2) && !is_dynamic(0, 1));
    }

    #[test]
    fn drops_grow_from_patches_along_connected_depth() {
        // A 12x5 grid: a body at 1.5 m over columns 0..6 (its depth rising 5 cm per column
        // from column 3: a rim), the wall at 3 m beyond.
        let (w, h) = (12, 5);
        let samples: Vec<u32> = (0..(w * h) as u32).collect();
        let z: Vec<f32> = (0..w * h)
            .map(|i| match i % w {
                0..=2 => 1.5,
                c @ 3..=5 => 1.5 + 0.05 * (c - 2) as f32,
                _ => 3.0,
            })
            .collect();
        let z = at_depths(&z);
        let unknown = vec![true; w * h];
        let seeded = |cells: &[(usize, usize)]| {
            let mut d = vec![false; w * h];
            for &(x, y) in cells {
                d[y * w + x] = true;
            }
            d
        };
        // A 2x2 patch (each with 3 dropped neighbours) seeds: the whole body goes, rim
        // included, the wall stays.
        let mut drop = seeded(&[(0, 1), (1, 1), (0, 2), (1, 2)]);
        grow_drops(&mut drop, &samples, &unknown, &z, (w, h), 64);
        for (i, &d) in drop.iter().enumerate() {
            assert_eq!(d, i % w < 6, "sample {i}");
        }
        // A lone dropped point (a flying pixel) stays alone.
        let mut drop = seeded(&[(1, 2)]);
        grow_drops(&mut drop, &samples, &unknown, &z, (w, h), 64);
        assert_eq!(drop.iter().filter(|&&d| d).count(), 1);
        // Growth stops after `rings` samples and at known points.
        let mut drop = seeded(&[(0, 1), (1, 1), (0, 2), (1, 2)]);
        let mut known = unknown.clone();
        for y in 0..h {
            known[y * w + 4] = false;
        }
        grow_drops(&mut drop, &samples, &known, &z, (w, h), 2);
        assert!((0..h).all(|y| drop[y * w + 3] && !drop[y * w + 4] && !drop[y * w + 5]));
        let mut drop = seeded(&[(0, 1), (1, 1), (0, 2), (1, 2)]);
        grow_drops(&mut drop, &samples, &unknown, &z, (w, h), 1);
        assert!(
            drop[2 * w + 2] && !drop[2 * w + 3],
            "one ring from column 1 is column 2"
        );
    }
}
