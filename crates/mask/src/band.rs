//! Steps 2–4 of the mask (bilateral filter, grey band, opening) on the region of interest
//! around the thermally covered pixels only.
//!
//! Outside the covered pixels' bounding box the band is 0 by definition, so the work is done
//! on that box padded by the filters' reach ([`Rect::around_covered`]): the padding holds
//! uncovered pixels (cold, band 0), exactly what the full frame holds there, so every OpenCV
//! result inside the box equals the full-frame result.
//!
//! The bilateral filter is run only where it can change the outcome. Its output is a
//! normalised, positively weighted mean of the window, so it lies between the window's
//! minimum and maximum; where the band test gives the same answer for every grey value in
//! that range, the filtered value is not needed. The window extremes come from an OpenCV
//! erosion and dilation; the filter then runs (on sub-rectangles of the same image, so its
//! borders see the true neighbours) only over strips around the undecided pixels — on
//! people's outlines and noise near a band edge.

use crate::{bytes, mat_ref, morph, MaskError, MaskSettings};
use opencv::core::{Mat, Rect as CvRect};
use opencv::imgproc;
use opencv::prelude::*;

/// An axis-aligned pixel rectangle (`w`, `h` > 0 when built by the functions here).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Rect {
    pub(crate) x: usize,
    pub(crate) y: usize,
    pub(crate) w: usize,
    pub(crate) h: usize,
}

impl Rect {
    /// The bounding box of the pixels where `valid > 0` in a `w`-wide image, and their count.
    pub(crate) fn of_nonzero(valid: &[u8], w: usize) -> (usize, Option<Rect>) {
        let mut count = 0;
        let (mut x0, mut x1, mut y0, mut y1) = (usize::MAX, 0, usize::MAX, 0);
        for (y, row) in valid.chunks_exact(w.max(1)).enumerate() {
            // A counting reduction vectorises; the searches run only on rows with pixels.
            let n = row.iter().map(|v| usize::from(*v > 0)).sum::<usize>();
            if n == 0 {
                continue;
            }
            count += n;
            let (first, last) = first_last_nonzero(row);
            (x0, x1) = (x0.min(first), x1.max(last));
            (y0, y1) = (y0.min(y), y);
        }
        let rect = (count > 0).then(|| Rect {
            x: x0,
            y: y0,
            w: x1 + 1 - x0,
            h: y1 + 1 - y0,
        });
        (count, rect)
    }

    /// This rectangle grown by `pad` pixels on every side, clipped to a `w` x `h` image.
    pub(crate) fn padded(&self, pad: usize, w: usize, h: usize) -> Rect {
        let (x, y) = (self.x.saturating_sub(pad), self.y.saturating_sub(pad));
        let x1 = (self.x + self.w + pad).min(w);
        let y1 = (self.y + self.h + pad).min(h);
        Rect {
            x,
            y,
            w: x1 - x,
            h: y1 - y,
        }
    }

    /// The covered box padded by the reach of the bilateral filter and the opening.
    pub(crate) fn around_covered(&self, s: &MaskSettings, w: usize, h: usize) -> Rect {
        let reach = (s.bilateral_diameter / 2 + s.erode + s.dilate + 2).max(0) as usize;
        self.padded(reach, w, h)
    }

    pub(crate) fn cv(&self) -> CvRect {
        CvRect::new(self.x as i32, self.y as i32, self.w as i32, self.h as i32)
    }
}

/// The first and last index of a nonzero byte in `row` (which has one): a search over
/// 32-byte blocks with an or-reduction each (which vectorises), then within the block.
fn first_last_nonzero(row: &[u8]) -> (usize, usize) {
    const B: usize = 32;
    let any = |b: &[u8]| b.iter().fold(0u8, |a, v| a | v) != 0;
    let blocks = row.len().div_ceil(B);
    let block = |k: usize| &row[k * B..((k + 1) * B).min(row.len())];
    let first = (0..blocks)
        .find(|&k| any(block(k)))
        .and_then(|k| block(k).iter().position(|v| *v > 0).map(|p| k * B + p))
        .unwrap_or(0);
    let last = (0..blocks)
        .rev()
        .find(|&k| any(block(k)))
        .and_then(|k| block(k).iter().rposition(|v| *v > 0).map(|p| k * B + p))
        .unwrap_or(0);
    (first, last)
}

/// Per-frame buffers of the band stage.
#[derive(Debug, Clone, Default)]
pub(crate) struct BandScratch {
    grey: Vec<u8>,
    band: Vec<u8>,
    /// Pixels whose band test depends on the filtered value.
    undecided: Vec<u8>,
    /// Per strip, which columns hold an undecided pixel.
    columns: Vec<u8>,
    low: Mat,
    high: Mat,
    filtered: Mat,
    eroded: Mat,
    opened: Mat,
}

/// Rows per strip over which the bilateral filter runs on column runs of undecided pixels.
const STRIP: usize = 64;
/// Undecided column runs closer than this are filtered together (one OpenCV call each).
const GAP: usize = 24;

/// The opened band (255 / 0) inside `roi` of a `w`-wide frame, row-major `roi.w` x `roi.h`,
/// into `out`. `thermal` and `valid` are the frame's registered thermal image and coverage.
#[allow(clippy::too_many_arguments)]
pub(crate) fn opened_band(
    thermal: &[u8],
    valid: &[u8],
    w: usize,
    roi: Rect,
    s: &MaskSettings,
    in_band: &[bool; 256],
    cold: u8,
    sc: &mut BandScratch,
    out: &mut Vec<u8>,
) -> Result<(), MaskError> {
    let (rw, rh) = (roi.w, roi.h);
    let n = rw * rh;
    // Uncovered pixels at the cold end, so they do not bleed into the band.
    sc.grey.clear();
    sc.grey.resize(n, cold);
    for (y, dst) in (roi.y..).zip(sc.grey.chunks_exact_mut(rw)) {
        let i = y * w + roi.x;
        let cells = dst
            .iter_mut()
            .zip(&thermal[i..i + rw])
            .zip(&valid[i..i + rw]);
        for ((d, &g), &c) in cells {
            *d = if c > 0 { g } else { cold };
        }
    }
    let covered = |k: usize| valid[(roi.y + k / rw) * w + roi.x + k % rw] > 0;
    sc.band.clear();
    sc.band.resize(n, 0);
    if s.bilateral_diameter > 0 {
        classify(roi, valid, w, s, in_band, sc)?;
    } else {
        for (k, b) in sc.band.iter_mut().enumerate() {
            *b = if covered(k) && in_band[sc.grey[k] as usize] {
                255
            } else {
                0
            };
        }
    }
    open_band(valid, w, roi, s, sc, out)
}

/// Step 4: the opening of `sc.band` (over `roi`), restricted to covered pixels, into `out`.
fn open_band(
    valid: &[u8],
    w: usize,
    roi: Rect,
    s: &MaskSettings,
    sc: &mut BandScratch,
    out: &mut Vec<u8>,
) -> Result<(), MaskError> {
    let (rw, rh) = (roi.w, roi.h);
    morph(&mat_ref(&sc.band, rw, rh)?, &mut sc.eroded, s.erode, true)?;
    morph(&sc.eroded, &mut sc.opened, s.dilate, false)?;
    let opened = bytes(&sc.opened)?;
    out.clear();
    for y in 0..rh {
        let i = (roi.y + y) * w + roi.x;
        let (o, c) = (&opened[y * rw..(y + 1) * rw], &valid[i..i + rw]);
        out.extend(o.iter().zip(c).map(|(o, c)| if *c > 0 { *o } else { 0 }));
    }
    Ok(())
}

/// Band of every covered pixel of `roi` into `sc.band`, filtering only where needed.
fn classify(
    roi: Rect,
    valid: &[u8],
    w: usize,
    s: &MaskSettings,
    in_band: &[bool; 256],
    sc: &mut BandScratch,
) -> Result<(), MaskError> {
    let (rw, rh) = (roi.w, roi.h);
    // Window extremes over the filter's square (its disc lies inside).
    let size = 2 * (s.bilateral_diameter / 2) + 1;
    let grey = mat_ref(&sc.grey, rw, rh)?;
    morph(&grey, &mut sc.low, size, true)?;
    morph(&grey, &mut sc.high, size, false)?;
    let (low, high) = (bytes(&sc.low)?, bytes(&sc.high)?);
    // in_band count over grey values [0, g): the test is constant on [a, b] when the count
    // over it is 0 or b - a + 1.
    let mut prefix = [0u16; 257];
    for g in 0..256 {
        prefix[g + 1] = prefix[g] + u16::from(in_band[g]);
    }
    sc.undecided.clear();
    sc.undecided.resize(rw * rh, 0);
    let interval = band_interval(in_band);
    let mut any = 0u8;
    for y in 0..rh {
        let i = (roi.y + y) * w + roi.x;
        let row = y * rw..(y + 1) * rw;
        let cells = sc.band[row.clone()]
            .iter_mut()
            .zip(&mut sc.undecided[row.clone()])
            .zip(low[row.clone()].iter().zip(&high[row]))
            .zip(&valid[i..i + rw]);
        match interval {
            // The usual band, an interval of grey values: comparisons only, so the loop
            // vectorises.
            Some((a, b)) => {
                for (((band, u), (&lo, &hi)), &c) in cells {
                    let inside = (lo >= a) & (hi <= b);
                    let outside = (hi < a) | (lo > b);
                    *band = if (c > 0) & inside { 255 } else { 0 };
                    *u = u8::from((c > 0) & !inside & !outside);
                    any |= *u;
                }
            }
            None => {
                for (((band, u), (&lo, &hi)), &c) in cells {
                    if c == 0 {
                        continue;
                    }
                    let inside = prefix[hi as usize + 1] - prefix[lo as usize];
                    if inside == 0 {
                        *band = 0;
                    } else if inside as usize == hi as usize - lo as usize + 1 {
                        *band = 255;
                    } else {
                        *u = 1;
                        any = 1;
                    }
                }
            }
        }
    }
    if any == 0 {
        return Ok(());
    }
    for y0 in (0..rh).step_by(STRIP) {
        let y1 = (y0 + STRIP).min(rh);
        sc.columns.clear();
        sc.columns.resize(rw, 0);
        for row in sc.undecided[y0 * rw..y1 * rw].chunks_exact(rw) {
            for (c, u) in sc.columns.iter_mut().zip(row) {
                *c |= *u;
            }
        }
        let mut x = 0;
        while let Some(start) = sc.columns[x..].iter().position(|c| *c != 0).map(|p| p + x) {
            // Extend the run over gaps shorter than GAP.
            let mut end = start + 1;
            let mut gap = 0;
            while end + gap < rw && gap < GAP {
                if sc.columns[end + gap] != 0 {
                    end += gap + 1;
                    gap = 0;
                } else {
                    gap += 1;
                }
            }
            let part = Rect {
                x: start,
                y: y0,
                w: end - start,
                h: y1 - y0,
            };
            let (band, undecided) = (&mut sc.band[..], &sc.undecided[..]);
            filter_part(
                &grey,
                rw,
                part,
                s,
                in_band,
                &mut sc.filtered,
                band,
                undecided,
            )?;
            x = end;
            if x >= rw {
                break;
            }
        }
    }
    Ok(())
}

/// The grey values of the band as one interval `[a, b]`, when they form one. An empty band
/// gives `[255, 0]`: nothing is decided inside, only the full window `[0, 255]` is left
/// undecided (and then filtered and tested exactly).
fn band_interval(in_band: &[bool; 256]) -> Option<(u8, u8)> {
    let first = in_band.iter().position(|b| *b);
    let last = in_band.iter().rposition(|b| *b);
    match (first, last) {
        (Some(a), Some(b)) => in_band[a..=b]
            .iter()
            .all(|v| *v)
            .then_some((a as u8, b as u8)),
        _ => Some((255, 0)),
    }
}

/// Bilateral filter over `part` of the `rw`-wide ROI image `grey` (its neighbours outside
/// `part` are read from `grey`), and the band test of the undecided pixels there.
#[allow(clippy::too_many_arguments)]
fn filter_part(
    grey: &impl MatTraitConst,
    rw: usize,
    part: Rect,
    s: &MaskSettings,
    in_band: &[bool; 256],
    filtered: &mut Mat,
    band: &mut [u8],
    undecided: &[u8],
) -> Result<(), MaskError> {
    let src = grey.roi(part.cv())?;
    imgproc::bilateral_filter(
        &src,
        filtered,
        s.bilateral_diameter,
        s.bilateral_sigma_color,
        s.bilateral_sigma_space,
        opencv::core::BORDER_REPLICATE,
    )?;
    for (dy, f) in bytes(filtered)?.chunks_exact(part.w).enumerate() {
        let k = (part.y + dy) * rw + part.x;
        let cells = band[k..k + part.w]
            .iter_mut()
            .zip(&undecided[k..k + part.w]);
        for ((b, &u), &g) in cells.zip(f) {
            if u != 0 {
                *b = if in_band[g as usize] { 255 } else { 0 };
            }
        }
    }
    Ok(())
}
