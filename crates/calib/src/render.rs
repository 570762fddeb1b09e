//! A small renderer of chessboard images through a [`PinholeCamera`], for tests and checks of
//! the detector (the full synthetic world lives in `rdh-synth`).
//!
//! The board has `(cols + 1) x (rows + 1)` squares around its inner corners, the square that
//! contains the board origin's upper-left neighbourhood dark, and a bright margin one square
//! wide (the quiet zone `findChessboardCorners` needs). Each pixel averages `samples²` rays
//! (box-filter anti-aliasing) cast through the distorted camera model; optional Gaussian blur
//! and deterministic Gaussian noise follow.

use crate::board::Board;
use crate::error::Result;
use nalgebra::{Point2, Point3, Vector3};
use opencv::core::{Mat, Size};
use opencv::imgproc;
use rdh_core::{Image, PinholeCamera, Pose};

/// How to render.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RenderOptions {
    /// Grey value of the dark squares.
    pub dark: f64,
    /// Grey value of the bright squares and the margin.
    pub bright: f64,
    /// Grey value where no board is seen.
    pub background: f64,
    /// Swap dark and bright everywhere (a thermal board of the other polarity).
    pub inverted: bool,
    /// Standard deviation of additive Gaussian noise, grey levels.
    pub noise: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// Standard deviation of a Gaussian blur, pixels (0 = none).
    pub blur_sigma: f64,
    /// Rays per pixel along each axis.
    pub samples: usize,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            dark: 30.0,
            bright: 220.0,
            background: 140.0,
            inverted: false,
            noise: 0.0,
            seed: 1,
            blur_sigma: 0.0,
            samples: 3,
        }
    }
}

/// A tiny deterministic generator (SplitMix64) with Gaussian samples (Box–Muller).
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal.
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// Grey value of the board at board-frame point (x, y), `None` outside board and margin.
fn board_value(board: &Board, x: f64, y: f64, dark: f64, bright: f64) -> Option<f64> {
    let s = board.square;
    // Squares i = 0..=cols span x in [(i - 1) s, i s]; the margin adds one more square around.
    let (i, j) = ((x / s).floor() + 1.0, (y / s).floor() + 1.0);
    let (ni, nj) = ((board.cols + 1) as f64, (board.rows + 1) as f64);
    if i < -1.0 || j < -1.0 || i > ni || j > nj {
        return None;
    }
    if i < 0.0 || j < 0.0 || i >= ni || j >= nj {
        return Some(bright);
    }
    Some(if (i + j) as i64 % 2 == 0 {
        dark
    } else {
        bright
    })
}

/// Render the board seen by `camera` at `cam_from_board` as an 8-bit grey image.
pub fn render_board(
    camera: &PinholeCamera,
    cam_from_board: &Pose,
    board: &Board,
    options: &RenderOptions,
) -> Result<Image<u8>> {
    let board_from_cam = cam_from_board.inverse();
    let origin = board_from_cam * Point3::origin();
    let (dark, bright) = if options.inverted {
        (options.bright, options.dark)
    } else {
        (options.dark, options.bright)
    };
    let n = options.samples.max(1);
    let mut values = vec![0.0f64; camera.width * camera.height];
    for y in 0..camera.height {
        for x in 0..camera.width {
            let mut acc = 0.0;
            for sy in 0..n {
                for sx in 0..n {
                    let px = Point2::new(
                        x as f64 - 0.5 + (sx as f64 + 0.5) / n as f64,
                        y as f64 - 0.5 + (sy as f64 + 0.5) / n as f64,
                    );
                    let value = camera.normalized(&px).and_then(|ray| {
                        let d = board_from_cam.rotation * Vector3::new(ray.x, ray.y, 1.0);
                        let t = -origin.z / d.z;
                        (d.z.abs() > 1e-12 && t > 0.0).then(|| {
                            let hit = origin + d * t;
                            board_value(board, hit.x, hit.y, dark, bright)
                        })?
                    });
                    acc += value.unwrap_or(options.background);
                }
            }
            values[y * camera.width + x] = acc / (n * n) as f64;
        }
    }
    if options.blur_sigma > 0.0 {
        let src = Image::from_vec(camera.width, camera.height, 1, values)?.to_mat()?;
        let mut dst = Mat::default();
        imgproc::gaussian_blur_def(&src, &mut dst, Size::new(0, 0), options.blur_sigma)?;
        values = Image::<f64>::from_mat(&dst)?.data;
    }
    let mut rng = Rng::new(options.seed);
    let data = values
        .iter()
        .map(|v| {
            let noisy = if options.noise > 0.0 {
                v + options.noise * rng.normal()
            } else {
                *v
            };
            noisy.round().clamp(0.0, 255.0) as u8
        })
        .collect();
    Ok(Image::from_vec(camera.width, camera.height, 1, data)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};
    use rdh_core::Distortion;

    #[test]
    fn corner_pixel_sits_between_dark_and_bright() {
        let board = Board::paper();
        let cam = PinholeCamera::new(200, 150, [250.0, 250.0, 99.5, 74.5], Distortion::NONE);
        // The board centre straight ahead.
        let c = board.centre();
        let pose = Pose::from_parts(
            Translation3::new(-c.x, -c.y, 0.5),
            UnitQuaternion::identity(),
        );
        let img = render_board(&cam, &pose, &board, &RenderOptions::default()).unwrap();
        // The centre corner is at the principal point: four pixels around it average out.
        let around = [(99, 74), (100, 74), (99, 75), (100, 75)]
            .iter()
            .map(|(x, y)| img.at(*x, *y) as f64)
            .sum::<f64>()
            / 4.0;
        assert!((around - 125.0).abs() < 3.0, "{around}");
        assert_eq!(img.at(0, 0), 140, "background");
        let mut rng = Rng::new(7);
        let m: f64 = (0..2000).map(|_| rng.normal()).sum::<f64>() / 2000.0;
        assert!(m.abs() < 0.1);
    }
}
