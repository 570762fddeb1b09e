//! Steps 5–7 of the mask: components of the opened band, their depth growing and the shape
//! check.
//!
//! Components exist only inside the thermal ROI, so labelling, seeding and the component
//! statistics run there; the growing itself may leave it (into unknown pixels). The growing
//! queue ends up holding every region pixel exactly once, so the shape statistics and the
//! person pixels are read from it instead of from a pass over the frame. Every loop visits
//! pixels in the same (raster, then queue) order as a full-frame pass would, so the result
//! is the same.

use crate::band::Rect;
use crate::{bytes, mat_ref, morph, Component, MaskError, MaskSettings, Scratch};
use opencv::core::CV_32S;
use opencv::imgproc;
use opencv::prelude::*;

/// A pixel `(x, y)` as a queue entry: coordinates rather than an index, so popping one
/// needs no division (the masker checks that both fit 16 bits).
fn pack(x: usize, y: usize) -> u32 {
    (y as u32) << 16 | x as u32
}

fn unpack(q: u32) -> (usize, usize) {
    ((q & 0xffff) as usize, (q >> 16) as usize)
}

fn index(q: u32, w: usize) -> usize {
    let (x, y) = unpack(q);
    y * w + x
}

/// The frame data the growing reads.
pub(crate) struct GrowInput<'a> {
    pub(crate) width: usize,
    pub(crate) height: usize,
    /// Depth, metres (0 = none).
    pub(crate) depth: &'a [f32],
    /// Undistorted normalised coordinates per depth pixel (NaN where unknown).
    pub(crate) bearings: &'a [[f32; 2]],
    /// Thermal coverage per depth pixel (> 0: covered).
    pub(crate) valid: &'a [u8],
    /// The thermal ROI that `Scratch::opened` covers.
    pub(crate) roi: Rect,
}

/// The components of a frame, and the box of the kept persons' pixels (`Scratch::person`).
pub(crate) struct Grown {
    pub(crate) components: Vec<Component>,
    pub(crate) person_box: Option<Rect>,
}

/// Label, grow and check the components of `sc.opened`; the kept persons' pixels go to
/// `sc.person` (255 over the returned box).
pub(crate) fn components(
    inp: &GrowInput<'_>,
    s: &MaskSettings,
    sc: &mut Scratch,
) -> Result<Grown, MaskError> {
    let (w, h) = (inp.width, inp.height);
    let roi = inp.roi;
    let (depth, bearings, valid) = (inp.depth, inp.bearings, inp.valid);
    // 5. Components (8-connected) of the opened band, on the box of its set pixels (the
    // zeros around them change no component).
    let (_, Some(bx)) = Rect::of_nonzero(&sc.opened, roi.w) else {
        return Ok(Grown {
            components: Vec::new(),
            person_box: None,
        });
    };
    let opened = mat_ref(&sc.opened, roi.w, roi.h)?;
    let count = imgproc::connected_components_with_stats(
        &opened.roi(bx.cv())?,
        &mut sc.labels,
        &mut sc.stats,
        &mut sc.centroids,
        8,
        CV_32S,
    )?;
    if !sc.labels.is_continuous() {
        return Err(MaskError::Settings(
            "internal: non-continuous labels".into(),
        ));
    }
    // The label box in frame coordinates.
    let bx = Rect {
        x: roi.x + bx.x,
        y: roi.y + bx.y,
        ..bx
    };
    let labels: &[i32] = sc.labels.data_typed::<i32>()?;
    // Map OpenCV labels to kept component ids (>= 1), or 0.
    let mut id_of = vec![0i32; count.max(1) as usize];
    let mut areas = Vec::new();
    for l in 1..count {
        let area = *sc.stats.at_2d::<i32>(l, imgproc::CC_STAT_AREA)? as usize;
        if area >= s.min_area {
            areas.push(area);
            id_of[l as usize] = areas.len() as i32;
        }
    }
    let k = areas.len();
    if k == 0 {
        return Ok(Grown {
            components: Vec::new(),
            person_box: None,
        });
    }
    // Region ids over the frame; the seeds (over the ROI) and the queue's start, in raster
    // order.
    sc.region.clear();
    sc.region.resize(w * h, 0);
    let region = &mut sc.region[..];
    sc.seeds.clear();
    sc.seeds.resize(roi.w * roi.h, 0);
    let queue = &mut sc.queue;
    queue.clear();
    for (y, lrow) in (bx.y..).zip(labels.chunks_exact(bx.w)) {
        let i0 = y * w + bx.x;
        let s0 = (y - roi.y) * roi.w + (bx.x - roi.x);
        let seeds = &mut sc.seeds[s0..s0 + bx.w];
        for (x, (&l, seed)) in (bx.x..).zip(lrow.iter().zip(seeds)) {
            let r = id_of.get(l as usize).copied().unwrap_or(0);
            if r > 0 {
                region[i0 + x - bx.x] = r;
                *seed = 255;
                queue.push(pack(x, y));
            }
        }
    }
    // Component 3D statistics from their thermal pixels.
    let mut depths: Vec<Vec<f32>> = vec![Vec::new(); k + 1];
    for &q in queue.iter() {
        let i = index(q, w);
        if depth[i] > 0.0 {
            depths[region[i] as usize].push(depth[i]);
        }
    }
    let median: Vec<f32> = depths
        .iter_mut()
        .map(|d| {
            if d.is_empty() {
                0.0
            } else {
                let m = d.len() / 2;
                *d.select_nth_unstable_by(m, |a, b| a.total_cmp(b)).1
            }
        })
        .collect();
    // Centroid (x, z) and y range of pixels near the median depth.
    let mut sx = vec![0f64; k + 1];
    let mut sz = vec![0f64; k + 1];
    let mut cnt = vec![0usize; k + 1];
    let mut ymin = vec![f32::INFINITY; k + 1];
    let mut ymax = vec![f32::NEG_INFINITY; k + 1];
    for &q in queue.iter() {
        let i = index(q, w);
        let (r, z, b) = (region[i] as usize, depth[i], bearings[i]);
        if z > 0.0 && !b[0].is_nan() && (z - median[r]).abs() < 0.4 {
            sx[r] += (b[0] * z) as f64;
            sz[r] += z as f64;
            cnt[r] += 1;
            let y = b[1] * z;
            ymin[r] = ymin[r].min(y);
            ymax[r] = ymax[r].max(y);
        }
    }
    let cx: Vec<f32> = (0..=k)
        .map(|r| (sx[r] / cnt[r].max(1) as f64) as f32)
        .collect();
    let cz: Vec<f32> = (0..=k)
        .map(|r| (sz[r] / cnt[r].max(1) as f64) as f32)
        .collect();
    // 6. Depth growing.
    if let Some(g) = s.grow {
        // Covered pixels may join only within 2 px of a component; all covered pixels lie
        // inside the ROI, and so does this dilation of the seeds.
        morph(
            &mat_ref(&sc.seeds, roi.w, roi.h)?,
            &mut sc.near_mat,
            5,
            false,
        )?;
        let near = bytes(&sc.near_mat)?;
        let near_at = |x: usize, y: usize| near[(y - roi.y) * roi.w + (x - roi.x)];
        let (mut gymin, mut gymax) = (ymin.clone(), ymax.clone());
        let r2 = g.radius * g.radius;
        let mut head = 0;
        while head < queue.len() {
            let q = queue[head];
            head += 1;
            let (x, y) = unpack(q);
            let i = y * w + x;
            let r = region[i] as usize;
            let zp = depth[i];
            if zp <= 0.0 || cnt[r] == 0 {
                continue;
            }
            let step = g.depth_step + g.depth_step_rel * zp;
            let (ccx, ccz) = (cx[r], cz[r]);
            let mut visit = |j: usize, jx: usize, jy: usize| {
                if region[j] != 0 || (valid[j] > 0 && near_at(jx, jy) == 0) {
                    return;
                }
                let z = depth[j];
                let b = bearings[j];
                if z <= 0.0 || b[0].is_nan() || (z - zp).abs() > step {
                    return;
                }
                let (px, py) = (b[0] * z, b[1] * z);
                let (dx, dz) = (px - ccx, z - ccz);
                if dx * dx + dz * dz > r2 {
                    return;
                }
                let lo = gymin[r].min(py);
                let hi = gymax[r].max(py);
                if hi - lo > g.max_height {
                    return;
                }
                gymin[r] = lo;
                gymax[r] = hi;
                region[j] = r as i32;
                queue.push(pack(jx, jy));
            };
            if x > 0 {
                visit(i - 1, x - 1, y);
            }
            if x + 1 < w {
                visit(i + 1, x + 1, y);
            }
            if y > 0 {
                visit(i - w, x, y - 1);
            }
            if y + 1 < h {
                visit(i + w, x, y + 1);
            }
        }
    }
    // 7. Shape statistics (every region pixel is in the queue once) and check.
    let mut grown = vec![0usize; k + 1];
    let mut border = vec![false; k + 1];
    let mut hy0 = vec![f32::INFINITY; k + 1];
    let mut hy1 = vec![f32::NEG_INFINITY; k + 1];
    for &q in queue.iter() {
        let (x, y) = unpack(q);
        let i = y * w + x;
        let r = region[i] as usize;
        grown[r] += 1;
        if y == 0 || y + 1 == h || x == 0 || x + 1 == w {
            border[r] = true;
        }
        let (z, b) = (depth[i], bearings[i]);
        if z > 0.0 && !b[0].is_nan() {
            hy0[r] = hy0[r].min(b[1] * z);
            hy1[r] = hy1[r].max(b[1] * z);
        }
    }
    let mut kept = vec![true; k + 1];
    let mut components = Vec::with_capacity(k);
    for r in 1..=k {
        let height = if hy1[r] >= hy0[r] {
            hy1[r] - hy0[r]
        } else {
            0.0
        };
        if let Some(c) = s.shape_check {
            kept[r] = height >= c.min_height || border[r];
        }
        components.push(Component {
            area: areas[r - 1],
            grown_area: grown[r],
            height_m: height,
            median_depth: median[r],
            touches_border: border[r],
            kept: kept[r],
        });
    }
    // The kept persons' pixels over their bounding box.
    let (mut x0, mut x1, mut y0, mut y1) = (usize::MAX, 0, usize::MAX, 0);
    for &q in queue.iter() {
        let (x, y) = unpack(q);
        if kept[region[y * w + x] as usize] {
            (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
        }
    }
    if x0 > x1 {
        return Ok(Grown {
            components,
            person_box: None,
        });
    }
    let pb = Rect {
        x: x0,
        y: y0,
        w: x1 + 1 - x0,
        h: y1 + 1 - y0,
    };
    sc.person.clear();
    sc.person.resize(pb.w * pb.h, 0);
    for &q in queue.iter() {
        let (x, y) = unpack(q);
        if kept[region[y * w + x] as usize] {
            sc.person[(y - pb.y) * pb.w + (x - pb.x)] = 255;
        }
    }
    Ok(Grown {
        components,
        person_box: Some(pb),
    })
}
