//! Sampling a target image at one depth row's projections, in fixed point.
//!
//! The float-to-pixel arithmetic (tap positions, bilinear weights) runs first over the whole
//! row in structure-of-arrays form so it vectorises; the gather of the 2x2 neighbourhood is
//! then plain integer work per pixel. Bilinear weights are quantised to 1/2048 per axis, so a
//! sample differs from the exact float interpolation by at most 255/1024 before rounding,
//! i.e. by at most one grey level after it.

use crate::target::Row;

/// Bits of the fixed-point bilinear weight per axis.
const BITS: u32 = 11;
/// A weight of one.
const ONE: u32 = 1 << BITS;

/// `x` truncated towards zero and clamped to `[0, max]` (`max` a whole number below 2^31);
/// NaN gives 0.
///
/// `as i32` would do, but its saturating semantics make LLVM convert lane by lane; the
/// unchecked conversion after an explicit clamp becomes one packed SSE2 instruction.
#[inline(always)]
pub(crate) fn trunc_clamped(x: f32, max: f32) -> i32 {
    let c = x.max(0.0).min(max);
    // SAFETY: `f32::max`/`min` return the non-NaN operand, so `c` is finite and in
    // `[0, max]`, which i32 represents.
    unsafe { c.to_int_unchecked::<i32>() }
}

/// How many pixels ahead [`bilinear_row`] prefetches its taps.
const PREFETCH: usize = 24;

/// Ask the CPU to bring `data[at]` into the cache (no effect when `at` is out of range).
#[inline(always)]
fn prefetch(data: &[u8], at: usize) {
    #[cfg(target_arch = "x86_64")]
    if at < data.len() {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // SAFETY: a prefetch never faults and does not change memory; the address is inside
        // `data` anyway.
        unsafe { _mm_prefetch::<_MM_HINT_T0>(data.as_ptr().wrapping_add(at).cast()) };
    }
}

/// One row's sampling taps: the top-left (or nearest) target pixel, the offsets to its right
/// and lower neighbours (0 at the image's last column / row, which clamps the 2x2
/// neighbourhood at the border) and the fixed-point weights of those neighbours.
#[derive(Debug, Clone, Default)]
pub(crate) struct Taps {
    pixel: Vec<u32>,
    right: Vec<u32>,
    down: Vec<u32>,
    wx: Vec<u32>,
    wy: Vec<u32>,
}

impl Taps {
    fn resize(&mut self, n: usize) {
        for v in [
            &mut self.pixel,
            &mut self.right,
            &mut self.down,
            &mut self.wx,
            &mut self.wy,
        ] {
            v.resize(n, 0);
        }
    }

    /// Bilinear taps of `row[..n]` in a `w` x `h` image (`w, h >= 1`).
    pub(crate) fn bilinear(&mut self, row: &Row, n: usize, w: usize, h: usize) {
        self.resize(n);
        let (wm, hm, wi) = (w as i32 - 1, h as i32 - 1, w as i32);
        let (u, v) = (&row.u[..n], &row.v[..n]);
        let pixel = &mut self.pixel[..n];
        let right = &mut self.right[..n];
        let down = &mut self.down[..n];
        let wx = &mut self.wx[..n];
        let wy = &mut self.wy[..n];
        for j in 0..n {
            // Seen points lie in [-0.5, w - 0.5): clamp to the border pixels like the model.
            let uf = u[j].max(0.0);
            let vf = v[j].max(0.0);
            let x0 = trunc_clamped(uf, wm as f32);
            let y0 = trunc_clamped(vf, hm as f32);
            let ax = (uf - x0 as f32).min(1.0);
            let ay = (vf - y0 as f32).min(1.0);
            pixel[j] = (y0 * wi + x0) as u32;
            right[j] = u32::from(x0 < wm);
            down[j] = if y0 < hm { wi as u32 } else { 0 };
            wx[j] = trunc_clamped(ax * ONE as f32 + 0.5, ONE as f32) as u32;
            wy[j] = trunc_clamped(ay * ONE as f32 + 0.5, ONE as f32) as u32;
        }
    }

    /// Nearest-pixel taps of `row[..n]` in a `w` x `h` image (`w, h >= 1`).
    pub(crate) fn nearest(&mut self, row: &Row, n: usize, w: usize, h: usize) {
        self.resize(n);
        let (wm, hm, wi) = (w as i32 - 1, h as i32 - 1, w as i32);
        let (u, v) = (&row.u[..n], &row.v[..n]);
        let pixel = &mut self.pixel[..n];
        for j in 0..n {
            let x = trunc_clamped(u[j] + 0.5, wm as f32);
            let y = trunc_clamped(v[j] + 0.5, hm as f32);
            pixel[j] = (y * wi + x) as u32;
        }
    }
}

/// Bilinear samples of `image` (`C` channels interleaved) at `taps` where `z > 0` into `out`
/// (`C` per pixel) and `valid` (255); other pixels are left untouched.
pub(crate) fn bilinear_row<const C: usize>(
    taps: &Taps,
    z: &[f32],
    image: &[u8],
    out: &mut [u8],
    valid: &mut [u8],
) {
    let n = z.len();
    let outs = out.chunks_exact_mut(C).take(n);
    for (j, (o, ok)) in outs.zip(valid.iter_mut()).enumerate() {
        if let Some(&p) = taps.pixel.get(j + PREFETCH) {
            let d = taps.down[j + PREFETCH] as usize;
            prefetch(image, p as usize * C);
            prefetch(image, (p as usize + d) * C);
        }
        if z[j] <= 0.0 {
            continue;
        }
        *ok = 255;
        let p00 = taps.pixel[j] as usize;
        let p10 = p00 + taps.right[j] as usize;
        let p01 = p00 + taps.down[j] as usize;
        let p11 = p01 + taps.right[j] as usize;
        let (wx, wy) = (taps.wx[j], taps.wy[j]);
        let (ix, iy) = (ONE - wx, ONE - wy);
        let (Some(a), Some(b), Some(c), Some(d)) = (
            image.get(p00 * C..p00 * C + C),
            image.get(p10 * C..p10 * C + C),
            image.get(p01 * C..p01 * C + C),
            image.get(p11 * C..p11 * C + C),
        ) else {
            // Taps are clamped into the image, whose size the caller checked.
            *ok = 0;
            continue;
        };
        for ch in 0..C {
            let top = a[ch] as u32 * ix + b[ch] as u32 * wx;
            let bottom = c[ch] as u32 * ix + d[ch] as u32 * wx;
            o[ch] = ((top * iy + bottom * wy + (1 << (2 * BITS - 1))) >> (2 * BITS)) as u8;
        }
    }
}

/// Nearest-pixel samples of `image` at `taps` where `z > 0`, like [`bilinear_row`].
pub(crate) fn nearest_row<const C: usize>(
    taps: &Taps,
    z: &[f32],
    image: &[u8],
    out: &mut [u8],
    valid: &mut [u8],
) {
    let n = z.len();
    let outs = out.chunks_exact_mut(C).take(n);
    for (j, (o, ok)) in outs.zip(valid.iter_mut()).enumerate() {
        if z[j] <= 0.0 {
            continue;
        }
        let p = taps.pixel[j] as usize;
        if let Some(src) = image.get(p * C..p * C + C) {
            // Element-wise: a constant-length loop, not a memcpy call per pixel.
            for (d, s) in o.iter_mut().zip(src) {
                *d = *s;
            }
            *ok = 255;
        }
    }
}
