//! Which depths a target camera can see each depth pixel at: a per-rig, depth-independent
//! prefilter so a frame projects only the depth pixels that can land in the target image.
//!
//! A depth pixel with ray `a = R (x, y, 1)` at depth `z` lands at normalised coordinates
//! `((z a_x + t_x) / (z a_z + t_z), (z a_y + t_y) / (z a_z + t_z))`. With `z a_z + t_z > 0`,
//! each bound `x_n >= x_min` etc. is linear in `z`, so the depths at which the point falls
//! inside a box of normalised coordinates form one interval `[z_lo, z_hi]`. The box is the
//! bounding box of every undistorted point the projection accepts (inside the image after
//! distortion and within the monotonic radius), found by sampling a fine grid and then
//! widened by several grid steps and by a share of its size, so it is conservative: the
//! interval test only ever skips points the projection would reject.
//!
//! The paper rig's thermal camera sees about a tenth of the depth frame; with this prefilter
//! a frame projects little more than that tenth into it.

use rdh_core::PinholeCamera;

/// Depth intervals per depth pixel, and per depth row the columns with a non-empty one.
#[derive(Debug, Clone)]
pub(crate) struct Reach {
    pub(crate) z_lo: Vec<f32>,
    pub(crate) z_hi: Vec<f32>,
    pub(crate) rows: Vec<(u32, u32)>,
}

/// Grid steps per axis when sampling the accepted region.
const GRID: usize = 400;

/// The bounding box `[x_min, x_max, y_min, y_max]` of the undistorted normalised points that
/// `cam` accepts (squared radius at most `r2_max`, distorted pixel within the half-pixel
/// margin of the image), widened to be conservative; `None` when it would be unbounded.
fn accepted_box(cam: &PinholeCamera, r2_max: f64) -> Option<[f64; 4]> {
    // Beyond 3x the image's half-diagonal nothing is accepted (see `Target::new`).
    let half_diag =
        ((cam.width as f64 / cam.fx).powi(2) + (cam.height as f64 / cam.fy).powi(2)).sqrt();
    let r = r2_max.sqrt().min(3.0 * half_diag);
    if !r.is_finite() || r <= 0.0 {
        return None;
    }
    let h = 2.0 * r / GRID as f64;
    // Widen the image by the largest pixel step between grid neighbours near it, so a point
    // between grid samples that lands inside is represented by a sample that lands near it.
    let pixel = |x: f64, y: f64| {
        let d = cam.distortion.distort(nalgebra::Vector2::new(x, y));
        (cam.fx * d.x + cam.cx, cam.fy * d.y + cam.cy)
    };
    let (w, hgt) = (cam.width as f64, cam.height as f64);
    let near_image = |p: (f64, f64)| p.0 > -w && p.0 < 2.0 * w && p.1 > -hgt && p.1 < 2.0 * hgt;
    let in_disc = |x: f64, y: f64| x * x + y * y <= r2_max + 4.0 * r * h;
    let mut step = 0.0f64;
    for i in 1..=GRID {
        let y = -r + i as f64 * h;
        for k in 1..=GRID {
            let x = -r + k as f64 * h;
            if !(in_disc(x, y) && in_disc(x - h, y) && in_disc(x, y - h)) {
                continue;
            }
            let (p, left, up) = (pixel(x, y), pixel(x - h, y), pixel(x, y - h));
            if near_image(p) || near_image(left) || near_image(up) {
                step = step.max((p.0 - left.0).abs() + (p.1 - left.1).abs());
                step = step.max((p.0 - up.0).abs() + (p.1 - up.1).abs());
            }
        }
    }
    let margin = 2.0 * step + 1.0;
    let (umin, umax) = (-0.5 - margin, cam.width as f64 - 0.5 + margin);
    let (vmin, vmax) = (-0.5 - margin, cam.height as f64 - 0.5 + margin);
    let mut b = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for i in 0..=GRID {
        for k in 0..=GRID {
            let (x, y) = (-r + k as f64 * h, -r + i as f64 * h);
            if !in_disc(x, y) {
                continue;
            }
            let (u, v) = pixel(x, y);
            if u >= umin && u <= umax && v >= vmin && v <= vmax {
                b = [b[0].min(x), b[1].max(x), b[2].min(y), b[3].max(y)];
            }
        }
    }
    if b[0] > b[1] {
        // Nothing accepted on the grid: keep a box around the whole disc rather than guess.
        return Some([-r, r, -r, r]);
    }
    let pad = 3.0 * h + 0.05 * (b[1] - b[0]).max(b[3] - b[2]);
    Some([b[0] - pad, b[1] + pad, b[2] - pad, b[3] + pad])
}

/// Intersect `[lo, hi]` with `{z : z a >= b}`.
fn at_least(lo: &mut f64, hi: &mut f64, a: f64, b: f64) {
    if a > 0.0 {
        *lo = lo.max(b / a);
    } else if a < 0.0 {
        *hi = hi.min(b / a);
    } else if b > 0.0 {
        *lo = f64::INFINITY;
    }
}

impl Reach {
    /// The reach of a target with rays `ray` (per depth pixel, NaN for no bearing),
    /// translation `t`, camera `cam` and accepted squared radius `r2_max`, for a depth
    /// image `width` pixels wide; `None` when the accepted region is unbounded.
    pub(crate) fn new(
        rays: [&[f32]; 3],
        t: [f32; 3],
        cam: &PinholeCamera,
        r2_max: f64,
        width: usize,
    ) -> Option<Reach> {
        let [x_min, x_max, y_min, y_max] = accepted_box(cam, r2_max)?;
        let t = t.map(f64::from);
        let n = rays[0].len();
        let (mut z_lo, mut z_hi) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let all = rays[0].iter().zip(rays[1]).zip(rays[2]);
        for ((&ax, &ay), &az) in all {
            let a = [ax, ay, az].map(f64::from);
            let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
            if a.iter().all(|v| v.is_finite()) {
                // In front of the target (the projection needs z_t > 1e-4).
                at_least(&mut lo, &mut hi, a[2], 1e-4 - t[2]);
                // x_n >= x_min  <=>  z (a_x - x_min a_z) >= x_min t_z - t_x, and so on.
                at_least(&mut lo, &mut hi, a[0] - x_min * a[2], x_min * t[2] - t[0]);
                at_least(&mut lo, &mut hi, x_max * a[2] - a[0], t[0] - x_max * t[2]);
                at_least(&mut lo, &mut hi, a[1] - y_min * a[2], y_min * t[2] - t[1]);
                at_least(&mut lo, &mut hi, y_max * a[2] - a[1], t[1] - y_max * t[2]);
            } else {
                lo = f64::INFINITY;
            }
            // Widen for float rounding; empty intervals stay empty.
            if lo <= hi {
                z_lo.push((lo * (1.0 - 1e-3)) as f32);
                z_hi.push((hi * (1.0 + 1e-3)).min(f32::MAX as f64) as f32);
            } else {
                z_lo.push(f32::INFINITY);
                z_hi.push(f32::NEG_INFINITY);
            }
        }
        let rows = z_lo
            .chunks(width.max(1))
            .zip(z_hi.chunks(width.max(1)))
            .map(|(lo, hi)| {
                let some = |j: &usize| lo[*j] <= hi[*j];
                let first = (0..lo.len()).find(some);
                let last = (0..lo.len()).rev().find(some);
                match (first, last) {
                    (Some(a), Some(b)) => (a as u32, b as u32 + 1),
                    _ => (0, 0),
                }
            })
            .collect();
        Some(Reach { z_lo, z_hi, rows })
    }

    /// The share of depth pixels that can be seen at some depth up to `max_depth`.
    pub(crate) fn share(&self, max_depth: f32) -> f64 {
        let seen = self
            .z_lo
            .iter()
            .zip(&self.z_hi)
            .filter(|(lo, hi)| **lo <= **hi && **lo <= max_depth)
            .count();
        seen as f64 / self.z_lo.len().max(1) as f64
    }

    /// The columns of depth row `row` (depths `z`, starting at depth pixel `base`) whose
    /// depth lies in their interval: `(lo, hi)`, empty when `lo >= hi`.
    #[inline(always)]
    pub(crate) fn span(&self, row: usize, base: usize, z: &[f32]) -> (usize, usize) {
        let (a, b) = self.rows.get(row).copied().unwrap_or((0, 0));
        let (a, b) = (a as usize, (b as usize).min(z.len()));
        if a >= b {
            return (0, 0);
        }
        let n = b - a;
        let (z, lo, hi) = (
            &z[a..b],
            &self.z_lo[base + a..][..n],
            &self.z_hi[base + a..][..n],
        );
        // Per block of 16 columns, whether any can be seen (an or-reduction, which
        // vectorises); the span is then block-aligned, which the projection's own test
        // trims to the exact columns.
        const B: usize = 16;
        let can = |zj: f32, l: f32, h: f32| u32::from((zj > 0.0) & (zj >= l) & (zj <= h));
        let any = |z: &[f32], lo: &[f32], hi: &[f32]| {
            let cols = z.iter().zip(lo).zip(hi);
            cols.fold(0u32, |acc, ((&zj, &l), &h)| acc | can(zj, l, h))
        };
        let (mut first, mut last) = (usize::MAX, 0usize);
        let blocks = z
            .chunks_exact(B)
            .zip(lo.chunks_exact(B))
            .zip(hi.chunks_exact(B));
        for (k, ((zb, lb), hb)) in blocks.enumerate() {
            if any(zb, lb, hb) != 0 {
                first = first.min(k * B);
                last = (k + 1) * B;
            }
        }
        let tail = n - n % B;
        if any(&z[tail..], &lo[tail..], &hi[tail..]) != 0 {
            first = first.min(tail);
            last = n;
        }
        if first >= last {
            (0, 0)
        } else {
            (a + first, a + last)
        }
    }
}
