//! One target camera (colour or thermal): its per-rig tables, the per-frame projection of the
//! lifted depth pixels, the z-buffer and the sampling into the depth frame.
//!
//! A frame costs two passes over the depth rows. The first projects each row into
//! structure-of-arrays row scratch (branch-free, so the compiler vectorises it), splats the
//! seen points into the z-buffer and remembers the span of columns the target sees in that
//! row. The second re-projects only that span — recomputing is cheaper than writing and
//! re-reading a frame-sized table of projections — tests occlusion and samples. On the paper
//! rig the thermal camera sees about a tenth of the depth frame, so its second pass is short.

use crate::reach::Reach;
use crate::sample::{trunc_clamped, Occlusion, Taps};
use crate::simd::Simd;
use crate::Sampling;
use rdh_core::{PinholeCamera, Pose};

/// One depth row's projections into a target, one array per quantity.
#[derive(Debug, Clone, Default)]
pub(crate) struct Row {
    /// Target pixel coordinates.
    pub(crate) u: Vec<f32>,
    pub(crate) v: Vec<f32>,
    /// Target depth, or 0 where the target does not see the point.
    pub(crate) z: Vec<f32>,
    /// Z-buffer cell of the target pixel (clamped into the grid, so always an index).
    pub(crate) cell: Vec<u32>,
}

impl Row {
    fn resize(&mut self, n: usize) {
        self.u.resize(n, 0.0);
        self.v.resize(n, 0.0);
        self.z.resize(n, 0.0);
        self.cell.resize(n, 0);
    }
}

/// One target camera with its per-rig tables and per-frame scratch.
#[derive(Debug, Clone)]
pub(crate) struct Target {
    pub(crate) width: usize,
    pub(crate) height: usize,
    t: [f32; 3],
    k: [f32; 4],
    dist: [f32; 5],
    has_distortion: bool,
    /// Largest accepted squared radius of undistorted normalised coordinates.
    r2_max: f32,
    /// Pixel-for-pixel the depth camera.
    pub(crate) identity: bool,
    /// Z-buffer cells per target pixel, and the grid.
    cell_inv: f32,
    grid_w: usize,
    grid_h: usize,
    /// Per depth pixel, the depth camera's ray `(x, y, 1)` rotated into the target camera
    /// (`R (x, y, 1)`, one array per coordinate), so `P_x = z_d · ray + t`; NaN where the
    /// depth pixel has no bearing. Empty for an identity target.
    ray_x: Vec<f32>,
    ray_y: Vec<f32>,
    ray_z: Vec<f32>,
    /// Per depth pixel, the depths at which the target can see it (when that prefilter pays).
    reach: Option<Reach>,
    /// The vector instructions the row loops may use.
    simd: Simd,
    /// Per-frame scratch.
    row: Row,
    taps: Taps,
    zbuf: Vec<f32>,
    /// Per depth row, the half-open column span the target sees this frame (empty: `lo == hi`).
    spans: Vec<(u32, u32)>,
}

/// [`Reach::span`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn reach_span_avx2(reach: &Reach, r: usize, base: usize, z: &[f32]) -> (usize, usize) {
    reach.span(r, base, z)
}

/// [`Reach::span`] compiled for AVX-512.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512bw,avx512vl,avx512dq")]
fn reach_span_avx512(reach: &Reach, r: usize, base: usize, z: &[f32]) -> (usize, usize) {
    reach.span(r, base, z)
}

/// The radius (undistorted, normalised) up to which the radial model is monotonic, i.e.
/// `d/dr (r · radial(r)) > 0`; infinity when it always is (scanned up to r = 10).
pub(crate) fn monotonic_radius(cam: &PinholeCamera) -> f64 {
    let d = cam.distortion;
    let mut r: f64 = 0.0;
    while r < 10.0 {
        let r2 = r * r;
        let deriv = 1.0 + 3.0 * d.k1 * r2 + 5.0 * d.k2 * r2 * r2 + 7.0 * d.k3 * r2 * r2 * r2;
        if deriv <= 0.0 {
            return r;
        }
        r += 0.001;
    }
    f64::INFINITY
}

impl Target {
    pub(crate) fn new(
        depth: &PinholeCamera,
        bearings: &[[f32; 2]],
        cam: &PinholeCamera,
        target_from_depth: &Pose,
        cell_factor: f32,
        max_depth: f32,
    ) -> Target {
        let rot = target_from_depth.rotation.to_rotation_matrix().into_inner();
        let tr = target_from_depth.translation.vector;
        let identity =
            cam == depth && target_from_depth.rotation.angle() < 1e-9 && tr.norm() < 1e-9;
        let d = cam.distortion.to_array();
        // Accept radii up to where the model stops being monotonic (or 3x the image's
        // half-diagonal in normalised units when that is smaller: farther points never land
        // inside the image with a sane lens).
        let half_diag =
            ((cam.width as f64 / cam.fx).powi(2) + (cam.height as f64 / cam.fy).powi(2)).sqrt();
        let r_max = monotonic_radius(cam).min(3.0 * half_diag);
        let ratio = (cam.fx / depth.fx).max(1.0) as f32;
        let cell = (ratio * cell_factor).max(1.0);
        let grid_w = ((cam.width as f32 / cell).ceil() as usize).max(1) + 1;
        let grid_h = ((cam.height as f32 / cell).ceil() as usize).max(1) + 1;
        let n = if identity { 0 } else { bearings.len() };
        let (mut ray_x, mut ray_y, mut ray_z) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        if !identity {
            for b in bearings {
                let (x, y) = (b[0] as f64, b[1] as f64);
                let ray = |r: usize| (rot[(r, 0)] * x + rot[(r, 1)] * y + rot[(r, 2)]) as f32;
                // NaN bearings stay NaN, so their target depth fails every test.
                ray_x.push(ray(0));
                ray_y.push(ray(1));
                ray_z.push(ray(2));
            }
        }
        let t = [tr.x as f32, tr.y as f32, tr.z as f32];
        let r2_max = (r_max * r_max).min(f32::MAX as f64) as f32;
        // The prefilter costs a read of two floats per depth pixel; it pays when the target
        // can see only part of the depth frame at any depth (the paper rig's thermal camera:
        // about half at some depth up to 20 m, about a tenth at a room's depths).
        let reach = if identity {
            None
        } else {
            Reach::new([&ray_x, &ray_y, &ray_z], t, cam, r2_max as f64, depth.width)
                .filter(|r| r.share(max_depth) < 0.9)
        };
        Target {
            width: cam.width,
            height: cam.height,
            t,
            k: [cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32],
            dist: d.map(|v| v as f32),
            has_distortion: !cam.distortion.is_zero(),
            r2_max,
            identity,
            cell_inv: 1.0 / cell,
            grid_w,
            grid_h,
            ray_x,
            ray_y,
            ray_z,
            reach,
            simd: Simd::detect(),
            row: Row::default(),
            taps: Taps::default(),
            zbuf: Vec::new(),
            spans: Vec::new(),
        }
    }

    /// Use `simd` (tests compare the variants; the caller must make sure the CPU has it).
    #[cfg(test)]
    pub(crate) fn force_simd(&mut self, simd: Simd) {
        self.simd = simd;
    }

    /// Project depths `z` of the depth pixels starting at `base` into `row[..z.len()]`.
    /// Returns the span of `row` that the target sees: `(lo, hi)`, empty when `lo >= hi`.
    fn project(&mut self, base: usize, z: &[f32]) -> (usize, usize) {
        let d = self.has_distortion;
        // SAFETY (both unsafe blocks): `simd` is what the CPU reported.
        match self.simd {
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 if d => return unsafe { self.project_span_avx512::<true>(base, z) },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => return unsafe { self.project_span_avx512::<false>(base, z) },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 if d => return unsafe { self.project_span_avx2::<true>(base, z) },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => return unsafe { self.project_span_avx2::<false>(base, z) },
            _ => {}
        }
        if d {
            self.project_span::<true>(base, z)
        } else {
            self.project_span::<false>(base, z)
        }
    }

    /// The columns of depth row `r` (depths `z`, from depth pixel `base`) that can land in
    /// the target: all without a prefilter.
    fn reach_span(&self, r: usize, base: usize, z: &[f32]) -> (usize, usize) {
        let Some(reach) = &self.reach else {
            return (0, z.len());
        };
        // SAFETY (both unsafe blocks): `simd` is what the CPU reported.
        match self.simd {
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { reach_span_avx512(reach, r, base, z) },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { reach_span_avx2(reach, r, base, z) },
            _ => reach.span(r, base, z),
        }
    }

    /// [`Target::project_span`] compiled for AVX2: twice the lanes of the SSE2 baseline.
    /// No FMA, so the results are bit for bit those of the baseline.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn project_span_avx2<const DISTORT: bool>(&mut self, base: usize, z: &[f32]) -> (usize, usize) {
        self.project_span::<DISTORT>(base, z)
    }

    /// [`Target::project_span`] compiled for AVX-512 (again without FMA).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512bw,avx512vl,avx512dq")]
    fn project_span_avx512<const DISTORT: bool>(
        &mut self,
        base: usize,
        z: &[f32],
    ) -> (usize, usize) {
        self.project_span::<DISTORT>(base, z)
    }

    /// Branch-free projection (so it vectorises): target (u, v), target depth or 0 where not
    /// seen, and z-buffer cell.
    #[inline(always)]
    fn project_span<const DISTORT: bool>(&mut self, base: usize, z: &[f32]) -> (usize, usize) {
        let n = z.len();
        let [t0, t1, t2] = self.t;
        let [fx, fy, cx, cy] = self.k;
        let [k1, k2, p1, p2, k3] = self.dist;
        let (umax, vmax) = (self.width as f32 - 0.5, self.height as f32 - 0.5);
        let r2_max = self.r2_max;
        let cell_inv = self.cell_inv;
        let (gx_max, gy_max) = (self.grid_w as i32 - 1, self.grid_h as i32 - 1);
        let gw = self.grid_w as i32;
        let ax = &self.ray_x[base..base + n];
        let ay = &self.ray_y[base..base + n];
        let az = &self.ray_z[base..base + n];
        let ou = &mut self.row.u[..n];
        let ov = &mut self.row.v[..n];
        let oz = &mut self.row.z[..n];
        let oc = &mut self.row.cell[..n];
        // The seen span, as min / max reductions (which vectorise, unlike a search).
        let (mut lo, mut hi) = (u32::MAX, 0u32);
        for j in 0..n {
            let zi = z[j];
            let zt = zi * az[j] + t2;
            let xt = zi * ax[j] + t0;
            let yt = zi * ay[j] + t1;
            let inv = 1.0 / zt;
            let (mut xn, mut yn) = (xt * inv, yt * inv);
            let rr = xn * xn + yn * yn;
            if DISTORT {
                let radial = 1.0 + rr * (k1 + rr * (k2 + rr * k3));
                let xd = xn * radial + 2.0 * p1 * xn * yn + p2 * (rr + 2.0 * xn * xn);
                let yd = yn * radial + p1 * (rr + 2.0 * yn * yn) + 2.0 * p2 * xn * yn;
                xn = xd;
                yn = yd;
            }
            let u = fx * xn + cx;
            let v = fy * yn + cy;
            // NaN (no bearing) fails every comparison.
            let ok = (zi > 0.0)
                & (zt > 1e-4)
                & (rr <= r2_max)
                & (u >= -0.5)
                & (v >= -0.5)
                & (u < umax)
                & (v < vmax);
            // Garbage for unseen points, but always inside the grid.
            let gx = trunc_clamped((u + 0.5) * cell_inv, gx_max as f32);
            let gy = trunc_clamped((v + 0.5) * cell_inv, gy_max as f32);
            ou[j] = u;
            ov[j] = v;
            oz[j] = if ok { zt } else { 0.0 };
            oc[j] = (gy * gw + gx) as u32;
            lo = lo.min(if ok { j as u32 } else { u32::MAX });
            hi = hi.max(if ok { j as u32 + 1 } else { 0 });
        }
        (lo as usize, hi as usize)
    }

    /// First pass: project every lifted depth pixel, splat the seen ones into the z-buffer
    /// (with `occlusion`) and record each row's seen span.
    pub(crate) fn project_all(&mut self, z: &[f32], depth_width: usize, occlusion: bool) {
        self.spans.clear();
        if self.identity || depth_width == 0 {
            return;
        }
        if occlusion {
            self.zbuf.clear();
            self.zbuf.resize(self.grid_w * self.grid_h, f32::INFINITY);
        }
        self.row.resize(depth_width);
        for (r, zrow) in z.chunks_exact(depth_width).enumerate() {
            let base = r * depth_width;
            // Only the columns that can land in the target at their depth.
            let (a, b) = self.reach_span(r, base, zrow);
            let (lo, hi) = if a < b {
                self.project(base + a, &zrow[a..b])
            } else {
                (0, 0)
            };
            if lo >= hi {
                self.spans.push((0, 0));
                continue;
            }
            if occlusion {
                let (z, cell) = (&self.row.z[lo..hi], &self.row.cell[lo..hi]);
                let last = self.zbuf.len() - 1;
                for (&zt, &c) in z.iter().zip(cell) {
                    // Branch-free: whether a point is nearer than its cell's is a coin toss
                    // on a flat surface, and the mispredictions cost more than the store.
                    let zt = if zt > 0.0 { zt } else { f32::INFINITY };
                    let b = &mut self.zbuf[(c as usize).min(last)];
                    *b = if zt < *b { zt } else { *b };
                }
            }
            let (lo, hi) = (a + lo, a + hi);
            self.spans.push((lo as u32, hi as u32));
        }
    }

    /// Second pass: sample `image` (`C` channels interleaved) at every seen, unoccluded point
    /// of the depth image `(z, depth_width)` into `out` and `valid` (`tolerance`: the
    /// z-buffer's absolute and relative tolerance, or `None` without occlusion); every other
    /// pixel gets 0.
    pub(crate) fn sample<const C: usize>(
        &mut self,
        (z, depth_width): (&[f32], usize),
        image: &[u8],
        sampling: Sampling,
        tolerance: Option<(f32, f32)>,
        out: &mut [u8],
        valid: &mut [u8],
    ) {
        out.fill(0);
        valid.fill(0);
        let spans = std::mem::take(&mut self.spans);
        for (r, &(lo, hi)) in spans.iter().enumerate() {
            let (lo, hi) = (lo as usize, hi as usize);
            if lo >= hi {
                continue;
            }
            let base = r * depth_width;
            self.project(base + lo, &z[base + lo..base + hi]);
            let n = hi - lo;
            let size = (self.width, self.height);
            let out = &mut out[(base + lo) * C..(base + hi) * C];
            let valid = &mut valid[base + lo..base + hi];
            let occlusion = tolerance.map(|(tol_abs, tol_rel)| Occlusion {
                zbuf: &self.zbuf,
                tol_abs,
                tol_rel,
            });
            self.taps.sample::<C>(
                &self.row,
                n,
                size,
                image,
                sampling,
                occlusion.as_ref(),
                self.simd,
                out,
                valid,
            );
        }
        self.spans = spans;
    }

    /// [`Target::sample`] of a 16-bit single-channel image (radiometric thermal counts).
    pub(crate) fn sample16(
        &mut self,
        (z, depth_width): (&[f32], usize),
        image: &[u16],
        sampling: Sampling,
        tolerance: Option<(f32, f32)>,
        out: &mut [u16],
        valid: &mut [u8],
    ) {
        out.fill(0);
        valid.fill(0);
        let spans = std::mem::take(&mut self.spans);
        for (r, &(lo, hi)) in spans.iter().enumerate() {
            let (lo, hi) = (lo as usize, hi as usize);
            if lo >= hi {
                continue;
            }
            let base = r * depth_width;
            self.project(base + lo, &z[base + lo..base + hi]);
            let size = (self.width, self.height);
            let occlusion = tolerance.map(|(tol_abs, tol_rel)| Occlusion {
                zbuf: &self.zbuf,
                tol_abs,
                tol_rel,
            });
            self.taps.sample16(
                &self.row,
                hi - lo,
                size,
                (image, sampling, occlusion.as_ref()),
                &mut out[base + lo..base + hi],
                &mut valid[base + lo..base + hi],
            );
        }
        self.spans = spans;
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use nalgebra::Point2;
    use rdh_core::Rig;

    /// The depth-interval prefilter never drops a point the projection accepts.
    #[test]
    fn reach_is_conservative_on_the_paper_rig() {
        let rig = Rig::paper();
        let d = rig.depth;
        let bearings: Vec<[f32; 2]> = (0..d.height)
            .flat_map(|v| (0..d.width).map(move |u| (u, v)))
            .map(|(u, v)| {
                d.normalized(&Point2::new(u as f64, v as f64))
                    .map(|n| [n.x as f32, n.y as f32])
                    .unwrap_or([f32::NAN; 2])
            })
            .collect();
        let t = rig.thermal.unwrap();
        let mut target = Target::new(&d, &bearings, &t.camera, &t.thermal_from_depth, 1.5, 20.0);
        let reach = target
            .reach
            .clone()
            .expect("the narrow thermal view uses the prefilter");
        target.row.resize(1);
        let (mut seen, mut kept) = (0, 0);
        for i in (0..d.width * d.height).step_by(13) {
            for k in 1..=200 {
                let z = 0.1 * k as f32;
                target.project(i, &[z]);
                if target.row.z[0] > 0.0 {
                    seen += 1;
                    let inside = z >= reach.z_lo[i] && z <= reach.z_hi[i];
                    kept += usize::from(inside);
                    assert!(inside, "pixel {i} at {z} m is seen but outside its reach");
                }
            }
        }
        assert!(seen > 1000 && kept == seen, "{seen} seen");
    }
}
