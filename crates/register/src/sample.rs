//! Sampling a target image at one depth row's projections, in fixed point.
//!
//! Three steps per row, each a tight loop over structure-of-arrays scratch: the tap positions
//! and bilinear weights (float arithmetic, vectorised); the gather of each tap's pixel as one
//! little-endian `u32` word (the only scattered memory access, nothing else in that loop);
//! the blend of the gathered words per channel (integer arithmetic, vectorised). Bilinear
//! weights are quantised to 1/2048 per axis, so a sample differs from the exact float
//! interpolation by at most 255/1024 before rounding, i.e. by at most one grey level after it.

use crate::simd::Simd;
use crate::target::Row;
use crate::Sampling;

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

/// One row's sampling taps and gathered pixels: the top-left (or nearest) target pixel, the
/// offset to its lower neighbour (0 at the image's last row, which clamps the 2x2
/// neighbourhood at the border), the fixed-point weights of the right and lower neighbours,
/// the four taps' pixels as words (channel `c` in bits `8c..8c + 8`) and the blended result.
#[derive(Debug, Clone, Default)]
pub(crate) struct Taps {
    pixel: Vec<u32>,
    down: Vec<u32>,
    wx: Vec<u32>,
    wy: Vec<u32>,
    g00: Vec<u32>,
    g10: Vec<u32>,
    g01: Vec<u32>,
    g11: Vec<u32>,
    /// Target depth where the point is kept (seen, not occluded), else 0.
    z: Vec<f32>,
    blended: Vec<u32>,
}

/// The z-buffer of a frame and its tolerances: a point is occluded when its target depth
/// exceeds its cell's nearest depth by more than `tol_abs + tol_rel · z`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Occlusion<'a> {
    pub(crate) zbuf: &'a [f32],
    pub(crate) tol_abs: f32,
    pub(crate) tol_rel: f32,
}

impl Taps {
    fn resize(&mut self, n: usize) {
        for v in [
            &mut self.pixel,
            &mut self.down,
            &mut self.wx,
            &mut self.wy,
            &mut self.g00,
            &mut self.g10,
            &mut self.g01,
            &mut self.g11,
            &mut self.blended,
        ] {
            v.resize(n, 0);
        }
        self.z.resize(n, 0.0);
    }

    /// Sample `image` (`w` x `h`, `C` channels interleaved, `w, h >= 1`) at `row[..n]` into
    /// `out` (`C` per pixel) and `valid`: the sample and 255 where the point is seen
    /// (`row.z > 0`) and not occluded, else 0. `simd`: what the CPU offers (detected by the
    /// caller) for the vectorised steps.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn sample<const C: usize>(
        &mut self,
        row: &Row,
        n: usize,
        (w, h): (usize, usize),
        image: &[u8],
        sampling: Sampling,
        occlusion: Option<&Occlusion<'_>>,
        simd: Simd,
        out: &mut [u8],
        valid: &mut [u8],
    ) {
        self.resize(n);
        let a = (image, sampling, occlusion);
        // SAFETY (both unsafe blocks): `simd` is what the CPU reported.
        match simd {
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { self.sample_avx512::<C>(row, n, (w, h), a, out, valid) },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { self.sample_avx2::<C>(row, n, (w, h), a, out, valid) },
            _ => self.sample_impl::<C>(row, n, (w, h), a, out, valid),
        }
    }

    /// [`Taps::sample`] compiled for AVX-512.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512bw,avx512vl,avx512dq")]
    fn sample_avx512<const C: usize>(
        &mut self,
        row: &Row,
        n: usize,
        size: (usize, usize),
        args: (&[u8], Sampling, Option<&Occlusion<'_>>),
        out: &mut [u8],
        valid: &mut [u8],
    ) {
        self.sample_impl::<C>(row, n, size, args, out, valid);
    }

    /// [`Taps::sample`] compiled for AVX2 (no FMA: bit for bit the baseline's results).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    fn sample_avx2<const C: usize>(
        &mut self,
        row: &Row,
        n: usize,
        size: (usize, usize),
        args: (&[u8], Sampling, Option<&Occlusion<'_>>),
        out: &mut [u8],
        valid: &mut [u8],
    ) {
        self.sample_impl::<C>(row, n, size, args, out, valid);
    }

    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn sample_impl<const C: usize>(
        &mut self,
        row: &Row,
        n: usize,
        (w, h): (usize, usize),
        (image, sampling, occlusion): (&[u8], Sampling, Option<&Occlusion<'_>>),
        out: &mut [u8],
        valid: &mut [u8],
    ) {
        self.keep(row, n, occlusion);
        match sampling {
            Sampling::Bilinear => {
                self.bilinear_taps(row, n, w, h);
                self.gather::<C>(image, n, true);
                self.blend::<C>();
            }
            Sampling::Nearest => {
                self.nearest_taps(row, n, w, h);
                self.gather::<C>(image, n, false);
                let mask = channel_mask::<C>();
                let z = &self.z[..n];
                for ((b, &g), &zj) in self.blended[..n].iter_mut().zip(&self.g00).zip(z) {
                    *b = if zj > 0.0 { g & mask } else { 0 };
                }
            }
        }
        let z = &self.z[..n];
        for ((o, ok), (&b, &zj)) in out
            .chunks_exact_mut(C)
            .zip(valid.iter_mut())
            .zip(self.blended[..n].iter().zip(z))
        {
            // Element-wise: a constant-length loop, not a memcpy call per pixel.
            for (d, s) in o.iter_mut().zip(b.to_le_bytes()) {
                *d = s;
            }
            *ok = if zj > 0.0 { 255 } else { 0 };
        }
    }

    /// [`Taps::sample`] for a 16-bit single-channel image (radiometric thermal counts), with
    /// the same taps, weights and validity. The blend needs 64-bit intermediates, so it has a
    /// loop of its own and leaves the 8-bit path untouched.
    pub(crate) fn sample16(
        &mut self,
        row: &Row,
        n: usize,
        (w, h): (usize, usize),
        (image, sampling, occlusion): (&[u16], Sampling, Option<&Occlusion<'_>>),
        out: &mut [u16],
        valid: &mut [u8],
    ) {
        self.resize(n);
        self.keep(row, n, occlusion);
        let at = |p: usize| image.get(p).copied().map_or(0, u32::from);
        match sampling {
            Sampling::Bilinear => {
                self.bilinear_taps(row, n, w, h);
                for j in 0..n {
                    let (p, d) = (self.pixel[j] as usize, self.down[j] as usize);
                    let (wx, wy) = (self.wx[j], self.wy[j]);
                    let (ix, iy) = (ONE - wx, ONE - wy);
                    // A right weight of 0 (last column) makes the right tap's value irrelevant.
                    let top = at(p) * ix + at(p + 1) * wx;
                    let bottom = at(p + d) * ix + at(p + d + 1) * wx;
                    let v = (u64::from(top) * u64::from(iy)
                        + u64::from(bottom) * u64::from(wy)
                        + (1 << (2 * BITS - 1)))
                        >> (2 * BITS);
                    self.blended[j] = v.min(u64::from(u16::MAX)) as u32;
                }
            }
            Sampling::Nearest => {
                self.nearest_taps(row, n, w, h);
                for j in 0..n {
                    self.blended[j] = at(self.pixel[j] as usize);
                }
            }
        }
        for ((o, ok), (&b, &zj)) in out
            .iter_mut()
            .zip(valid.iter_mut())
            .zip(self.blended[..n].iter().zip(&self.z[..n]))
        {
            let seen = zj > 0.0;
            *o = if seen { b as u16 } else { 0 };
            *ok = if seen { 255 } else { 0 };
        }
    }

    /// Bilinear taps of `row[..n]`.
    #[inline(always)]
    fn bilinear_taps(&mut self, row: &Row, n: usize, w: usize, h: usize) {
        let (wm, hm, wi) = (w as i32 - 1, h as i32 - 1, w as i32);
        let (u, v) = (&row.u[..n], &row.v[..n]);
        let pixel = &mut self.pixel[..n];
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
            down[j] = if y0 < hm { wi as u32 } else { 0 };
            // At the last column the right tap is the tap itself, which a right weight of 0
            // gives exactly (and the gather may then read any byte for it).
            let wxj = trunc_clamped(ax * ONE as f32 + 0.5, ONE as f32) as u32;
            wx[j] = if x0 < wm { wxj } else { 0 };
            wy[j] = trunc_clamped(ay * ONE as f32 + 0.5, ONE as f32) as u32;
        }
    }

    /// Nearest-pixel taps of `row[..n]`.
    #[inline(always)]
    fn nearest_taps(&mut self, row: &Row, n: usize, w: usize, h: usize) {
        let (wm, hm, wi) = (w as i32 - 1, h as i32 - 1, w as i32);
        let (u, v) = (&row.u[..n], &row.v[..n]);
        let pixel = &mut self.pixel[..n];
        for j in 0..n {
            let x = trunc_clamped(u[j] + 0.5, wm as f32);
            let y = trunc_clamped(v[j] + 0.5, hm as f32);
            pixel[j] = (y * wi + x) as u32;
        }
    }

    /// The target depth of each point that is seen and not occluded, else 0.
    #[inline(always)]
    fn keep(&mut self, row: &Row, n: usize, occlusion: Option<&Occlusion<'_>>) {
        let z = self.z[..n].iter_mut().zip(&row.z[..n]);
        match occlusion.and_then(|o| Some((o, o.zbuf.len().checked_sub(1)?))) {
            None => z.for_each(|(k, &zt)| *k = zt),
            Some((o, last)) => {
                for ((k, &zt), &c) in z.zip(&row.cell[..n]) {
                    // Cells are in the grid already; the `min` lets the compiler drop the
                    // bounds check and gather.
                    let near = o.zbuf[(c as usize).min(last)];
                    *k = if zt > near + o.tol_abs + o.tol_rel * zt {
                        0.0
                    } else {
                        zt
                    };
                }
            }
        }
    }

    /// The taps' pixels as words; all four bilinear taps with `bilinear`, else the first.
    /// A tap and its right neighbour are adjacent in memory, so one load reads both.
    #[inline(always)]
    fn gather<const C: usize>(&mut self, image: &[u8], n: usize, bilinear: bool) {
        if !bilinear {
            for (g, &p) in self.g00[..n].iter_mut().zip(&self.pixel[..n]) {
                *g = pair::<C>(image, p as usize) as u32;
            }
            return;
        }
        prefetch_rows::<C>(image, &self.pixel[..n], &self.down[..n]);
        let taps = self.pixel[..n].iter().zip(&self.down[..n]);
        let words = self.g00[..n]
            .iter_mut()
            .zip(&mut self.g10[..n])
            .zip(self.g01[..n].iter_mut().zip(&mut self.g11[..n]));
        let bits = 8 * C as u32;
        for ((&p, &d), ((g00, g10), (g01, g11))) in taps.zip(words) {
            let top = pair::<C>(image, p as usize);
            let bottom = pair::<C>(image, (p + d) as usize);
            *g00 = top as u32;
            *g10 = (top >> bits) as u32;
            *g01 = bottom as u32;
            *g11 = (bottom >> bits) as u32;
        }
    }

    /// Bilinear blend of the gathered words per channel; 0 where the point is not kept.
    #[inline(always)]
    fn blend<const C: usize>(&mut self) {
        let z = &self.z[..];
        let n = z.len();
        let (g00, g10) = (&self.g00[..n], &self.g10[..n]);
        let (g01, g11) = (&self.g01[..n], &self.g11[..n]);
        let (wx, wy) = (&self.wx[..n], &self.wy[..n]);
        let out = &mut self.blended[..n];
        for j in 0..n {
            let (wx, wy) = (wx[j], wy[j]);
            let (ix, iy) = (ONE - wx, ONE - wy);
            let mut word = 0u32;
            for ch in 0..C {
                let s = 8 * ch as u32;
                let c = |g: u32| (g >> s) & 0xff;
                let top = c(g00[j]) * ix + c(g10[j]) * wx;
                let bottom = c(g01[j]) * ix + c(g11[j]) * wx;
                let val = (top * iy + bottom * wy + (1 << (2 * BITS - 1))) >> (2 * BITS);
                word |= val << s;
            }
            out[j] = if z[j] > 0.0 { word } else { 0 };
        }
    }
}

/// One tap in this many is prefetched. Consecutive taps lie about 9 bytes apart (a depth
/// pixel covers about 3 colour pixels), so this is about one hint per 64-byte cache line;
/// measured on the paper rig, 8 beat 2, 4, 6 and 16.
const PREFETCH_STEP: usize = 8;

/// Ask the cache for the image bytes of a row's taps, top and bottom image row, before the
/// gather reads them.
///
/// The colour image (6 MB at 1920x1080) does not fit the core's L2; each depth row reads two
/// image rows, and without the hints the gather waits on their cache lines one by one.
#[inline(always)]
fn prefetch_rows<const C: usize>(image: &[u8], pixel: &[u32], down: &[u32]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let last = image.len().saturating_sub(1);
        let base = image.as_ptr();
        for (&p, &d) in pixel.iter().zip(down).step_by(PREFETCH_STEP) {
            let top = (p as usize * C).min(last);
            let bottom = ((p + d) as usize * C).min(last);
            // SAFETY: both offsets are inside `image` (a prefetch never faults anyway).
            unsafe {
                _mm_prefetch::<_MM_HINT_T0>(base.add(top).cast());
                _mm_prefetch::<_MM_HINT_T0>(base.add(bottom).cast());
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (image, pixel, down);
}

/// The bits of a word that hold `C` channels.
fn channel_mask<const C: usize>() -> u32 {
    if C >= 4 {
        u32::MAX
    } else {
        (1u32 << (8 * C)) - 1
    }
}

/// Pixels `p` and `p + 1` of `image` (`C` channels) as one little-endian word: channel `c`
/// of pixel `p` in bits `8c..8c + 8`, of pixel `p + 1` in bits `8 (C + c)..`; bytes past the
/// image read as 0 (only at its last pixel: taps are clamped into the image, whose size the
/// caller checked). For `C = 3` the top two bytes are garbage.
#[inline(always)]
fn pair<const C: usize>(image: &[u8], p: usize) -> u64 {
    let o = p * C;
    if C == 1 {
        if let Some(b) = image.get(o..o + 2) {
            return u64::from(u16::from_le_bytes([b[0], b[1]]));
        }
    } else if let Some(b) = image.get(o..o + 8) {
        return u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]);
    }
    let mut b = [0u8; 8];
    let rest = image.get(o..).unwrap_or(&[]);
    for (d, s) in b.iter_mut().zip(rest.iter().take(2 * C)) {
        *d = *s;
    }
    u64::from_le_bytes(b)
}
