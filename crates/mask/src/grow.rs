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
use crate::{bytes, mat_ref, morph, Component, GrowSettings, MaskError, MaskSettings, Scratch};
use opencv::core::CV_32S;
use opencv::imgproc;
use opencv::prelude::*;

/// Size of the square within which covered pixels may join a component.
const NEAR: usize = 5;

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
    /// Thermal coverage per depth pixel (> 0: covered; all inside `roi`).
    pub(crate) valid: &'a [u8],
    /// The thermal ROI that `Scratch::opened` covers.
    pub(crate) roi: Rect,
}

/// The components of a frame, and the box of the kept persons' pixels (255 in the
/// frame-sized `Scratch::person`).
pub(crate) struct Grown {
    pub(crate) components: Vec<Component>,
    pub(crate) person_box: Option<Rect>,
}

/// Label, grow and check the components of `sc.opened`; the kept persons' pixels go to
/// `sc.person` (255; all inside the returned box).
pub(crate) fn components(
    inp: &GrowInput<'_>,
    s: &MaskSettings,
    sc: &mut Scratch,
) -> Result<Grown, MaskError> {
    let Some(labelled) = label(inp, s, sc)? else {
        return Ok(Grown {
            components: Vec::new(),
            person_box: None,
        });
    };
    let stats = seed(inp, &labelled, sc)?;
    if let Some(g) = s.grow {
        grow(inp, g, &stats, sc)?;
    }
    Ok(check_shapes(inp, s, &labelled, &stats, sc))
}

/// The components of the opened band that are large enough.
struct Labelled {
    /// The box of the band's set pixels, frame coordinates; `Scratch::labels` covers it.
    bx: Rect,
    /// OpenCV label -> kept component id (>= 1), or 0.
    id_of: Vec<i32>,
    /// Thermal pixels of each kept component (id - 1).
    areas: Vec<usize>,
}

/// Step 5, components (8-connected) of the opened band, on the box of its set pixels (the zeros
/// around them change no component); `None` when no component is large enough.
fn label(
    inp: &GrowInput<'_>,
    s: &MaskSettings,
    sc: &mut Scratch,
) -> Result<Option<Labelled>, MaskError> {
    let roi = inp.roi;
    let (_, Some(bx)) = Rect::of_nonzero(&sc.opened, roi.w) else {
        return Ok(None);
    };
    let opened = mat_ref(&sc.opened, roi.w, roi.h)?;
    // Labels only: the areas are counted below, which is cheaper than OpenCV's statistics
    // (bounding boxes and centroids the mask does not use).
    let count = imgproc::connected_components(&opened.roi(bx.cv())?, &mut sc.labels, 8, CV_32S)?;
    if !sc.labels.is_continuous() {
        return Err(MaskError::Settings(
            "internal: non-continuous labels".into(),
        ));
    }
    let labels: &[i32] = sc.labels.data_typed::<i32>()?;
    let mut area_of = vec![0usize; count.max(1) as usize];
    for &l in labels {
        if let Some(a) = area_of.get_mut(l as usize) {
            *a += 1;
        }
    }
    let mut id_of = vec![0i32; count.max(1) as usize];
    let mut areas = Vec::new();
    for (l, &area) in area_of.iter().enumerate().skip(1) {
        if area >= s.min_area {
            areas.push(area);
            id_of[l] = areas.len() as i32;
        }
    }
    if areas.is_empty() {
        return Ok(None);
    }
    Ok(Some(Labelled {
        bx: Rect {
            x: roi.x + bx.x,
            y: roi.y + bx.y,
            ..bx
        },
        id_of,
        areas,
    }))
}

/// Per component (index = id; 0 unused): the 3D statistics of its thermal pixels.
struct Seeded {
    /// The seed box: the label box grown by the reach of the seeds' dilation.
    sb: Rect,
    /// Median depth, metres.
    median: Vec<f32>,
    /// Pixels near the median depth, and their centroid (x, z) and y range, metres.
    cnt: Vec<usize>,
    cx: Vec<f32>,
    cz: Vec<f32>,
    ymin: Vec<f32>,
    ymax: Vec<f32>,
}

/// Region ids over the frame, the seeds and the queue's start (in raster order), and the
/// components' statistics from their thermal pixels.
fn seed(inp: &GrowInput<'_>, labelled: &Labelled, sc: &mut Scratch) -> Result<Seeded, MaskError> {
    let (w, h, depth, bearings) = (inp.width, inp.height, inp.depth, inp.bearings);
    let (bx, id_of) = (labelled.bx, &labelled.id_of);
    let k = labelled.areas.len();
    let labels: &[i32] = sc.labels.data_typed::<i32>()?;
    sc.region.clear();
    sc.region.resize(w * h, 0);
    let region = &mut sc.region[..];
    let sb = bx.padded(NEAR / 2, w, h);
    sc.seeds.clear();
    sc.seeds.resize(sb.w * sb.h, 0);
    let queue = &mut sc.queue;
    queue.clear();
    // Depths of each component's thermal pixels (buffers kept between frames).
    let depths = &mut sc.depths;
    depths.resize_with(k + 1, Vec::new);
    depths.iter_mut().for_each(Vec::clear);
    for (y, lrow) in (bx.y..).zip(labels.chunks_exact(bx.w)) {
        let i0 = y * w + bx.x;
        let s0 = (y - sb.y) * sb.w + (bx.x - sb.x);
        let seeds = &mut sc.seeds[s0..s0 + bx.w];
        for (x, (&l, seed)) in (bx.x..).zip(lrow.iter().zip(seeds)) {
            let r = id_of.get(l as usize).copied().unwrap_or(0);
            if r > 0 {
                let i = i0 + x - bx.x;
                region[i] = r;
                *seed = 255;
                queue.push(pack(x, y));
                if depth[i] > 0.0 {
                    depths[r as usize].push(depth[i]);
                }
            }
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
    Ok(Seeded {
        sb,
        median,
        cnt,
        cx,
        cz,
        ymin,
        ymax,
    })
}

/// Step 6, depth growing: breadth-first from the seeds over depth pixels within a depth step of
/// their neighbour, inside the component's cylinder and height; every pixel taken joins the
/// queue.
fn grow(
    inp: &GrowInput<'_>,
    g: GrowSettings,
    st: &Seeded,
    sc: &mut Scratch,
) -> Result<(), MaskError> {
    let (w, h, roi, sb) = (inp.width, inp.height, inp.roi, st.sb);
    let (depth, bearings, valid) = (inp.depth, inp.bearings, inp.valid);
    let region = &mut sc.region[..];
    let queue = &mut sc.queue;
    // Covered pixels may join only within 2 px of a component. Those that may not are
    // marked -1 in `region`, so one test rejects them and pixels already taken.
    morph(
        &mat_ref(&sc.seeds, sb.w, sb.h)?,
        &mut sc.near_mat,
        NEAR as i32,
        false,
    )?;
    let near = bytes(&sc.near_mat)?;
    // Branch-free per row segment (outside the seed box nothing is near), so it
    // vectorises.
    let block = |r: &mut [i32], c: &[u8], near: Option<&[u8]>| match near {
        Some(n) => {
            for ((r, &c), &n) in r.iter_mut().zip(c).zip(n) {
                *r = if c > 0 && n == 0 && *r == 0 { -1 } else { *r };
            }
        }
        None => {
            for (r, &c) in r.iter_mut().zip(c) {
                *r = if c > 0 && *r == 0 { -1 } else { *r };
            }
        }
    };
    for y in roi.y..roi.y + roi.h {
        let i0 = y * w;
        let (a, b) = (roi.x, roi.x + roi.w);
        if y < sb.y || y >= sb.y + sb.h {
            block(&mut region[i0 + a..i0 + b], &valid[i0 + a..i0 + b], None);
            continue;
        }
        let (sa, se) = (sb.x, sb.x + sb.w);
        let nrow = &near[(y - sb.y) * sb.w..(y - sb.y + 1) * sb.w];
        block(&mut region[i0 + a..i0 + sa], &valid[i0 + a..i0 + sa], None);
        block(
            &mut region[i0 + sa..i0 + se],
            &valid[i0 + sa..i0 + se],
            Some(nrow),
        );
        block(&mut region[i0 + se..i0 + b], &valid[i0 + se..i0 + b], None);
    }
    let (mut gymin, mut gymax) = (st.ymin.clone(), st.ymax.clone());
    let r2 = g.radius * g.radius;
    let mut head = 0;
    while head < queue.len() {
        let q = queue[head];
        head += 1;
        let (x, y) = unpack(q);
        let i = y * w + x;
        let r = region[i] as usize;
        let zp = depth[i];
        if zp <= 0.0 || st.cnt[r] == 0 {
            continue;
        }
        let step = g.depth_step + g.depth_step_rel * zp;
        let (ccx, ccz) = (st.cx[r], st.cz[r]);
        let mut visit = |j: usize, jx: usize, jy: usize| {
            if region[j] != 0 {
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
    Ok(())
}

/// Step 7, shape statistics (every region pixel is in the queue once) and check; the kept
/// components' pixels go to `sc.person`. Without the check every component is kept, so the
/// same pass marks the persons.
fn check_shapes(
    inp: &GrowInput<'_>,
    s: &MaskSettings,
    labelled: &Labelled,
    st: &Seeded,
    sc: &mut Scratch,
) -> Grown {
    let (w, h, depth, bearings) = (inp.width, inp.height, inp.depth, inp.bearings);
    let k = labelled.areas.len();
    let (region, queue) = (&sc.region[..], &sc.queue);
    sc.person.clear();
    sc.person.resize(w * h, 0);
    let person = &mut sc.person[..];
    let all_kept = s.shape_check.is_none();
    let mut grown = vec![0usize; k + 1];
    let mut border = vec![false; k + 1];
    let mut hy0 = vec![f32::INFINITY; k + 1];
    let mut hy1 = vec![f32::NEG_INFINITY; k + 1];
    let mut bounds = Bounds::default();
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
        if all_kept {
            person[i] = 255;
            bounds.add(x, y);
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
            area: labelled.areas[r - 1],
            grown_area: grown[r],
            height_m: height,
            median_depth: st.median[r],
            touches_border: border[r],
            kept: kept[r],
        });
    }
    if !all_kept {
        for &q in queue.iter() {
            let (x, y) = unpack(q);
            let i = y * w + x;
            if kept[region[i] as usize] {
                person[i] = 255;
                bounds.add(x, y);
            }
        }
    }
    Grown {
        components,
        person_box: bounds.rect(),
    }
}

/// A growing bounding box of pixels.
struct Bounds {
    x0: usize,
    x1: usize,
    y0: usize,
    y1: usize,
}

impl Default for Bounds {
    fn default() -> Self {
        Bounds {
            x0: usize::MAX,
            x1: 0,
            y0: usize::MAX,
            y1: 0,
        }
    }
}

impl Bounds {
    fn add(&mut self, x: usize, y: usize) {
        self.x0 = self.x0.min(x);
        self.x1 = self.x1.max(x);
        self.y0 = self.y0.min(y);
        self.y1 = self.y1.max(y);
    }

    fn rect(&self) -> Option<Rect> {
        (self.x0 <= self.x1).then(|| Rect {
            x: self.x0,
            y: self.y0,
            w: self.x1 + 1 - self.x0,
            h: self.y1 + 1 - self.y0,
        })
    }
}
