//! Sensor models: what the Kinect V2 depth and IR cameras, the colour camera and the thermal
//! camera make of a noise-free render.
//!
//! - **Depth** (Kinect V2 time of flight): depth along the optical axis with Gaussian noise
//!   `σ(z, θ) = (1.2 mm + 0.4 mm/m² (z − 0.5 m)²) · (1 + 0.4 min(1/cos θ − 1, 4))` growing with
//!   range and incidence angle; no measurement (0) outside 0.5–4.5 m, at grazing incidence
//!   (cos θ < 0.1) and for 0.2 % random dropouts; *flying pixels* at depth edges: where a 4-neighbour
//!   differs by more than 4 cm + 2 %, the pixel is, with probability 0.5, moved to a random blend of
//!   its own and the neighbour's depth, and with probability 0.15 dropped. Written in millimetres.
//! - **Colour**: optics blur (3x3 binomial), then Gaussian noise `σ = 1.5 + 1 % of the value`
//!   grey levels per channel, 8 bit.
//! - **Thermal**: temperature blurred by a Gaussian (the optics, σ given in pixels), Gaussian
//!   noise of `netd` °C, then the 8-bit mapping of the rig:
//!   black-hot `grey = 255 (t_max − T) / (t_max − t_min)`, white-hot `255 (T − t_min) / (t_max − t_min)`,
//!   rounded and clamped to 0..255. Pixels without a valid ray are 0.
//!   Radiometric output ([`radiometric_image`]) writes the same noisy temperatures as 16-bit
//!   counts, `count = round((T + 273.15 − offset) / kelvin_per_count)` (FLIR TemperatureLinear:
//!   0.01 K per count, offset 0). Automatic gain ([`AgcState`]) maps each frame's own range
//!   (noisy minimum to maximum, smoothed over frames) onto the 8 bits.
//! - **IR**: active-illumination intensity (albedo · cos θ / range²) with a gain, blur and noise.
//!
//! Noise is a pure function of (seed, frame, stream, pixel), so renders are reproducible.

use crate::render::{CameraRender, NO_OBJECT};
use crate::rng::{gauss, hash3, mix, unit};
use rdh_core::image::{DepthMmImage, GrayImage, Image, RgbImage};
use rdh_core::ThermalPolarity;

/// `x.round().clamp(0.0, max)` as an integer, without the library call the per-pixel
/// conversions otherwise spend much of their time in. For `x >= 0`,
/// `trunc(x + (0.5 - 2⁻⁵⁴))` is `x` rounded half away from zero for every double (the sum
/// rounds up to the next integer exactly when the fraction is at least one half); negative
/// values and NaN clamp to 0 either way.
#[inline]
fn round_clamp(x: f64, max: u16) -> u16 {
    if x >= 0.0 {
        ((x + 0.499_999_999_999_999_94) as u64).min(u64::from(max)) as u16
    } else {
        0
    }
}

/// Stream tags for noise keys.
pub mod stream {
    /// Depth noise.
    pub const DEPTH: i64 = 1;
    /// Colour noise.
    pub const RGB: i64 = 2;
    /// Thermal noise.
    pub const THERMAL: i64 = 3;
    /// IR noise.
    pub const IR: i64 = 4;
}

/// Parameters of the depth model (defaults: Kinect V2-like).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DepthModel {
    /// Nearest measured depth, metres.
    pub min_range: f64,
    /// Farthest measured depth, metres.
    pub max_range: f64,
    /// Noise at the near limit, metres.
    pub sigma0: f64,
    /// Quadratic growth of the noise, metres per metre².
    pub sigma_quadratic: f64,
    /// Probability that an edge pixel flies.
    pub flying_probability: f64,
    /// Probability that an edge pixel is dropped.
    pub edge_dropout: f64,
    /// Random dropout probability elsewhere.
    pub dropout: f64,
}

impl Default for DepthModel {
    fn default() -> Self {
        DepthModel {
            min_range: 0.5,
            max_range: 4.5,
            sigma0: 0.0012,
            sigma_quadratic: 0.0004,
            flying_probability: 0.5,
            edge_dropout: 0.15,
            dropout: 0.002,
        }
    }
}

impl DepthModel {
    /// Standard deviation of the depth noise at depth `z` and incidence cosine `cos`.
    pub fn sigma(&self, z: f64, cos: f64) -> f64 {
        let base = self.sigma0 + self.sigma_quadratic * (z - self.min_range).max(0.0).powi(2);
        let angle = (1.0 / cos.max(1e-3) - 1.0).min(4.0);
        base * (1.0 + 0.4 * angle)
    }

    /// The depth image (millimetres, 0 = no measurement) of a render; `key` seeds the noise.
    pub fn apply(&self, render: &CameraRender, key: u64) -> DepthMmImage {
        let (w, h) = (render.width, render.height);
        let mut out = DepthMmImage::new(w, h, 1);
        for y in 0..h {
            for x in 0..w {
                let p = render.at(x, y);
                if p.object == NO_OBJECT || p.z <= 0.0 {
                    continue;
                }
                let z = p.z as f64;
                let i = y * w + x;
                let hsh = hash3(key, stream::DEPTH, i as i64, 0);
                // Depth edge: the 4-neighbour with the largest jump.
                let mut jump = 0.0f64;
                let mut other = z;
                for (dx, dy) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let q = render.at(nx as usize, ny as usize);
                    if q.z <= 0.0 {
                        continue;
                    }
                    let dz = (q.z as f64 - z).abs();
                    if dz > jump {
                        jump = dz;
                        other = q.z as f64;
                    }
                }
                let mut measured = z;
                let r = unit(hsh);
                if jump > 0.04 + 0.02 * z {
                    if r < self.edge_dropout {
                        continue;
                    }
                    if r < self.edge_dropout + self.flying_probability {
                        let blend = 0.15 + 0.7 * unit(hash3(key, stream::DEPTH, i as i64, 1));
                        measured = z + blend * (other - z);
                    }
                } else if r < self.dropout {
                    continue;
                }
                if (p.cos_incidence as f64) < 0.1 {
                    continue;
                }
                if measured < self.min_range || measured > self.max_range {
                    continue;
                }
                let noisy = measured
                    + self.sigma(measured, p.cos_incidence as f64)
                        * gauss(hash3(key, stream::DEPTH, i as i64, 2));
                out.data[i] = round_clamp(noisy * 1000.0, 65534);
            }
        }
        out
    }
}

/// Noise-free depth in millimetres (0 where nothing is seen), no range limits.
pub fn true_depth_mm(render: &CameraRender) -> DepthMmImage {
    DepthMmImage {
        width: render.width,
        height: render.height,
        channels: 1,
        data: render
            .pixels
            .iter()
            .map(|p| round_clamp(p.z as f64 * 1000.0, 65534))
            .collect(),
    }
}

/// Separable blur of a multi-channel float image with a symmetric kernel (edges clamped).
pub fn blur(data: &mut [f32], w: usize, h: usize, channels: usize, kernel: &[f32]) {
    let r = kernel.len() / 2;
    if r == 0 || w == 0 || h == 0 {
        return;
    }
    let c = channels;
    let mut tmp = vec![0.0f32; data.len()];
    // Horizontal pass, row by row.
    for y in 0..h {
        let row = &data[y * w * c..(y + 1) * w * c];
        let out = &mut tmp[y * w * c..(y + 1) * w * c];
        for x in 0..w {
            let interior = x >= r && x + r < w;
            for ch in 0..c {
                let mut acc = 0.0;
                if interior {
                    let window = row[(x - r) * c + ch..].iter().step_by(c);
                    for (kv, v) in kernel.iter().zip(window) {
                        acc += kv * v;
                    }
                } else {
                    for (k, kv) in kernel.iter().enumerate() {
                        let xx = (x + k).saturating_sub(r).min(w - 1);
                        acc += kv * row[xx * c + ch];
                    }
                }
                out[x * c + ch] = acc;
            }
        }
    }
    // Vertical pass: accumulate whole rows.
    let stride = w * c;
    for y in 0..h {
        let out = &mut data[y * stride..(y + 1) * stride];
        out.iter_mut().for_each(|v| *v = 0.0);
        for (k, kv) in kernel.iter().enumerate() {
            let yy = (y + k).saturating_sub(r).min(h - 1);
            let src = &tmp[yy * stride..(yy + 1) * stride];
            for (o, s) in out.iter_mut().zip(src) {
                *o += kv * s;
            }
        }
    }
}

/// A normalised Gaussian kernel of standard deviation `sigma` pixels (radius 3σ, at least 1).
pub fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    if sigma <= 0.05 {
        return vec![1.0];
    }
    let r = (3.0 * sigma).ceil().max(1.0) as i64;
    let raw: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = raw.iter().sum();
    raw.iter().map(|v| (v / sum) as f32).collect()
}

/// Convert 0..1 to an 8-bit value with Gaussian noise of `sigma` grey levels.
#[inline]
fn quantise(v: f32, sigma: f64, h: u64) -> u8 {
    round_clamp(v as f64 * 255.0 + sigma * gauss(h), 255) as u8
}

/// The colour image of a render: blur, noise, 8 bit.
pub fn colour_image(render: &CameraRender, key: u64, noise: bool) -> RgbImage {
    let (w, h) = (render.width, render.height);
    let mut data: Vec<f32> = render.pixels.iter().flat_map(|p| p.colour).collect();
    if noise {
        blur(&mut data, w, h, 3, &[0.25, 0.5, 0.25]);
    }
    let key_rgb = hash3(key, stream::RGB, 0, 0);
    let bytes = data
        .iter()
        .enumerate()
        .map(|(i, v)| {
            if noise {
                let sigma = 1.5 + 0.01 * 255.0 * *v as f64;
                quantise(
                    *v,
                    sigma,
                    mix(key_rgb ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)),
                )
            } else {
                quantise(*v, 0.0, 0)
            }
        })
        .collect();
    RgbImage {
        width: w,
        height: h,
        channels: 3,
        data: bytes,
    }
}

/// The 8-bit mapping of the thermal camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalMapping {
    /// Polarity.
    pub polarity: ThermalPolarity,
    /// °C at the cold end.
    pub temp_min: f64,
    /// °C at the hot end.
    pub temp_max: f64,
}

impl ThermalMapping {
    /// Grey value of a temperature (rounded, clamped).
    #[inline]
    pub fn grey(&self, t: f64) -> u8 {
        let s = (t - self.temp_min) / (self.temp_max - self.temp_min);
        let s = match self.polarity {
            ThermalPolarity::BlackHot => 1.0 - s,
            ThermalPolarity::WhiteHot => s,
        };
        round_clamp(255.0 * s, 255) as u8
    }
}

/// The temperatures a thermal camera measures in a render: optics blur (σ pixels), noise
/// (`netd` °C); `None` where the pixel has no valid ray. Pixels that see nothing (cannot
/// happen inside a room) take `empty` °C.
pub fn measured_temperatures(
    render: &CameraRender,
    empty: f64,
    blur_sigma: f64,
    netd: f64,
    key: u64,
) -> Vec<Option<f64>> {
    let (w, h) = (render.width, render.height);
    let mut temps: Vec<f32> = render
        .pixels
        .iter()
        .map(|p| {
            if p.object == NO_OBJECT {
                empty as f32
            } else {
                p.temperature
            }
        })
        .collect();
    blur(&mut temps, w, h, 1, &gaussian_kernel(blur_sigma));
    temps
        .iter()
        .enumerate()
        .map(|(i, t)| {
            render.pixels[i]
                .valid_ray
                .then(|| *t as f64 + netd * gauss(hash3(key, stream::THERMAL, i as i64, 0)))
        })
        .collect()
}

/// The thermal image of a render: optics blur (σ pixels), noise (°C), mapping.
pub fn thermal_image(
    render: &CameraRender,
    mapping: &ThermalMapping,
    blur_sigma: f64,
    netd: f64,
    key: u64,
) -> GrayImage {
    let temps = measured_temperatures(render, mapping.temp_min, blur_sigma, netd, key);
    grey_image(render.width, render.height, &temps, mapping)
}

/// Measured temperatures through an 8-bit mapping (0 where there is no value).
pub fn grey_image(
    width: usize,
    height: usize,
    temps: &[Option<f64>],
    mapping: &ThermalMapping,
) -> GrayImage {
    GrayImage {
        width,
        height,
        channels: 1,
        data: temps
            .iter()
            .map(|t| t.map_or(0, |t| mapping.grey(t)))
            .collect(),
    }
}

/// Measured temperatures as radiometric counts, `T [K] = kelvin_offset + count ·
/// kelvin_per_count` (rounded, clamped to 16 bits; 0 where there is no value).
pub fn radiometric_image(
    width: usize,
    height: usize,
    temps: &[Option<f64>],
    kelvin_per_count: f64,
    kelvin_offset: f64,
) -> Image<u16> {
    let count = |t: f64| {
        round_clamp(
            (t + rdh_core::calibration::ZERO_CELSIUS_IN_KELVIN - kelvin_offset) / kelvin_per_count,
            65535,
        )
    };
    Image {
        width,
        height,
        channels: 1,
        data: temps.iter().map(|t| t.map_or(0, count)).collect(),
    }
}

/// The range (°C) an automatic-gain camera stretches over its 8 bits, frame after frame: each
/// frame's own minimum and maximum, followed with exponential smoothing (real AGC avoids
/// flicker by adapting over a few frames).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgcState {
    /// Weight of the previous range in each update (0 = no smoothing).
    pub smoothing: f64,
    range: Option<[f64; 2]>,
}

/// Smallest range an automatic gain stretches over 8 bits, °C (a uniform view would otherwise
/// amplify noise without bound; cameras limit their gain the same way).
pub const AGC_MIN_SPAN: f64 = 2.0;

impl AgcState {
    /// A camera that has seen nothing yet.
    pub fn new(smoothing: f64) -> AgcState {
        AgcState {
            smoothing: smoothing.clamp(0.0, 0.99),
            range: None,
        }
    }

    /// Take a frame's measured `[min, max]` and return the range its image is stretched over.
    pub fn update(&mut self, frame: [f64; 2]) -> [f64; 2] {
        let a = self.smoothing;
        let next = match self.range {
            None => frame,
            Some([lo, hi]) => [a * lo + (1.0 - a) * frame[0], a * hi + (1.0 - a) * frame[1]],
        };
        let mid = 0.5 * (next[0] + next[1]);
        let half = 0.5 * (next[1] - next[0]).max(AGC_MIN_SPAN);
        self.range = Some(next);
        [mid - half, mid + half]
    }
}

/// The minimum and maximum of measured temperatures (`None` when there is none).
pub fn temperature_span(temps: &[Option<f64>]) -> Option<[f64; 2]> {
    temps.iter().flatten().fold(None, |acc, &t| match acc {
        None => Some([t, t]),
        Some([lo, hi]) => Some([lo.min(t), hi.max(t)]),
    })
}

/// The Kinect IR image of a render: intensity · gain, blur, noise, 8 bit.
pub fn ir_image(render: &CameraRender, gain: f32, blur_sigma: f64, key: u64) -> GrayImage {
    let (w, h) = (render.width, render.height);
    let mut v: Vec<f32> = render
        .pixels
        .iter()
        .map(|p| (p.ir * gain).min(1.2))
        .collect();
    blur(&mut v, w, h, 1, &gaussian_kernel(blur_sigma));
    let data = v
        .iter()
        .enumerate()
        .map(|(i, x)| {
            quantise(
                *x,
                2.0 + 0.02 * 255.0 * *x as f64,
                hash3(key, stream::IR, i as i64, 0),
            )
        })
        .collect();
    GrayImage {
        width: w,
        height: h,
        channels: 1,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::PixelSample;

    fn flat_render(w: usize, h: usize, z: f32) -> CameraRender {
        CameraRender {
            width: w,
            height: h,
            pixels: vec![
                PixelSample {
                    z,
                    object: 0,
                    cos_incidence: 1.0,
                    valid_ray: true,
                    ..PixelSample::EMPTY
                };
                w * h
            ],
        }
    }

    fn stats(img: &DepthMmImage) -> (f64, f64, usize) {
        let v: Vec<f64> = img
            .data
            .iter()
            .filter(|d| **d > 0)
            .map(|d| *d as f64)
            .collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
        (mean, var.sqrt(), v.len())
    }

    #[test]
    fn depth_noise_grows_with_range_and_range_is_limited() {
        let m = DepthModel::default();
        let (mean1, sd1, n1) = stats(&m.apply(&flat_render(100, 100, 1.0), 1));
        let (mean4, sd4, _) = stats(&m.apply(&flat_render(100, 100, 4.0), 1));
        assert!((mean1 - 1000.0).abs() < 0.2, "{mean1}");
        assert!((mean4 - 4000.0).abs() < 0.5, "{mean4}");
        // sigma(1 m) = 1.3 mm, sigma(4 m) = 6.1 mm (rounding to mm adds 0.29 mm in quadrature).
        assert!((sd1 - 1.33).abs() < 0.15, "{sd1}");
        assert!((sd4 - 6.1).abs() < 0.4, "{sd4}");
        assert!(n1 > 9900 && n1 < 10000, "dropouts: {n1}");
        let near = m.apply(&flat_render(10, 10, 0.4), 1);
        let far = m.apply(&flat_render(10, 10, 4.7), 1);
        assert!(near.data.iter().chain(&far.data).all(|d| *d == 0));
    }

    #[test]
    fn depth_edges_fly() {
        let mut r = flat_render(40, 40, 2.0);
        for y in 0..40 {
            for x in 20..40 {
                r.pixels[y * 40 + x].z = 3.0;
            }
        }
        let img = DepthModel::default().apply(&r, 5);
        let (mut flying, mut dropped) = (0, 0);
        for y in 0..40 {
            for x in [19, 20] {
                let d = img.data[y * 40 + x];
                if d == 0 {
                    dropped += 1;
                } else if d > 2100 && d < 2900 {
                    flying += 1;
                }
            }
        }
        assert!(flying > 25 && flying < 55, "{flying} flying of 80");
        assert!(dropped > 3 && dropped < 25, "{dropped} dropped of 80");
        // Away from the edge nothing flies.
        assert!(img.data[5 * 40 + 5].abs_diff(2000) < 15);
    }

    #[test]
    fn radiometric_counts_are_exact_temperatures() {
        let t = [Some(35.0), Some(-273.15), None, Some(1000.0)];
        let img = radiometric_image(4, 1, &t, 0.01, 0.0);
        assert_eq!(img.data, vec![30815, 0, 0, 65535]);
        // 0.1 K per count: 36.96 °C = 310.11 K = 3101.1 counts.
        let img = radiometric_image(1, 1, &[Some(36.96)], 0.1, 0.0);
        assert_eq!(img.data[0], 3101);
    }

    #[test]
    fn agc_follows_the_frame_range_with_smoothing() {
        let mut agc = AgcState::new(0.5);
        assert_eq!(agc.update([20.0, 36.0]), [20.0, 36.0]);
        // A hot object enters: the range moves half way each frame.
        assert_eq!(agc.update([20.0, 48.0]), [20.0, 42.0]);
        assert_eq!(agc.update([20.0, 48.0]), [20.0, 45.0]);
        // A uniform view is not stretched below the minimum span.
        let mut flat = AgcState::new(0.0);
        assert_eq!(flat.update([22.0, 22.1]), [21.05, 23.05]);
        assert_eq!(
            temperature_span(&[None, Some(3.0), Some(-1.0)]),
            Some([-1.0, 3.0])
        );
        assert_eq!(temperature_span(&[None]), None);
    }

    #[test]
    fn thermal_mapping_follows_the_rig_formula() {
        let m = ThermalMapping {
            polarity: ThermalPolarity::BlackHot,
            temp_min: 20.0,
            temp_max: 36.0,
        };
        assert_eq!(m.grey(36.0), 0);
        assert_eq!(m.grey(20.0), 255);
        assert_eq!(m.grey(34.0), 32);
        assert_eq!(m.grey(50.0), 0);
        let white = ThermalMapping {
            polarity: ThermalPolarity::WhiteHot,
            ..m
        };
        assert_eq!(white.grey(34.0), 223);
    }
}
