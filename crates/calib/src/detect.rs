//! Chessboard detection in one image, robust to the thermal camera's quirks.
//!
//! Attempts, in order, until one finds every inner corner (partial boards are "not found"):
//! 1. OpenCV's sector-based detector `findChessboardCornersSB` on the image (downscaled to at
//!    most [`SB_SIDE`] pixels): fast (tens of milliseconds) and robust to blur and noise.
//! 2. The classic `findChessboardCorners` (adaptive threshold, then also histogram
//!    normalisation) on copies of growing size ([`SEARCH_SIDES`]: it gets very slow on large,
//!    smooth boards, and small boards need upscaling).
//! 3. Fallbacks (unless [`DetectOptions::fallbacks`] is off), each with the classic detector:
//!    the inverted image (a thermal board of inverted polarity), CLAHE (local contrast for
//!    low-contrast thermal images), a blurred percentile stretch (noisy, low-contrast images),
//!    each also inverted; last the sector-based detector in its exhaustive mode on the image and
//!    its inverse.
//!
//! Sub-pixel accuracy: every detection, whichever detector found it, is refined with
//! `cornerSubPix` on the original grey image (its gradient-based solution does not depend on
//! polarity or contrast scale); the window's half size is 0.45 times the smallest distance
//! between neighbouring corners, so it never reaches a neighbouring corner, and at most
//! [`DetectOptions::max_subpix_half_window`]. (On rendered boards with known corners the
//! sector-based detector's own corners are less noisy on the small squares of an IR image,
//! 0.27–0.30 vs 0.33–0.37 px RMS, but biased by up to 0.1 px, which moved the depth->RGB
//! translation by 2 mm; after `cornerSubPix` the bias is below 0.04 px.)
//!
//! Why the sector-based detector first: on rendered calibration sets the classic detector took
//! 0.3–2 s per image (12 s on a large, blurred thermal board at full size) and found the small
//! IR boards only on upscaled copies, while the sector-based one found every board in 20–80 ms.
//! Both give the same corners after `cornerSubPix`.
//!
//! The board is 180°-symmetric (see [`crate::board`]); a detection is returned in the order that
//! puts the first corner nearer the image's top-left corner. That makes cameras of a rig agree in
//! most views; [`crate::extrinsics::resolve_flips`] settles the rest by geometry.

use crate::board::Board;
use crate::cv::from_points2f;
use crate::error::{CalibError, Result};
use nalgebra::Point2;
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Size, TermCriteria, TermCriteria_Type, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use rdh_core::Image;
use serde::Serialize;

/// Which attempt found the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DetectionMethod {
    /// `findChessboardCornersSB` on the image (the first attempt).
    SectorBased,
    /// `findChessboardCorners` on the image.
    Plain,
    /// ... on the inverted image.
    Inverted,
    /// ... on the CLAHE-enhanced image.
    Clahe,
    /// ... on the inverted CLAHE-enhanced image.
    ClaheInverted,
    /// ... on the blurred, percentile-stretched image.
    Stretched,
    /// ... on the inverted blurred, percentile-stretched image.
    StretchedInverted,
    /// `findChessboardCornersSB`, exhaustive, on the image.
    SectorBasedExhaustive,
    /// `findChessboardCornersSB`, exhaustive, on the inverted image.
    SectorBasedExhaustiveInverted,
    /// Given directly (synthetic corners, tests), not detected.
    Given,
}

/// Detection settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectOptions {
    /// Try the fallbacks when both detectors fail on the image as it is (default true).
    pub fallbacks: bool,
    /// Largest half size of the `cornerSubPix` window, pixels (default 11, as OpenCV's
    /// calibration sample: on the real chessboards larger windows are worse, RMS 0.34 -> 0.59
    /// px with 25, as lens distortion bends the edges; on blurred rendered thermal boards 25
    /// is better, 0.15 -> 0.12 px).
    pub max_subpix_half_window: i32,
}

impl Default for DetectOptions {
    fn default() -> Self {
        DetectOptions {
            fallbacks: true,
            max_subpix_half_window: 11,
        }
    }
}

/// A complete board found in an image.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// Every inner corner, in board order (see [`crate::board`]), pixels.
    pub corners: Vec<Point2<f64>>,
    /// The attempt that found it.
    pub method: DetectionMethod,
}

/// An 8-bit grey image of a 1-, 3- (RGB) or 4-channel (RGBA) 8-bit image.
pub fn to_gray(image: &Image<u8>) -> Result<Image<u8>> {
    match image.channels {
        1 => Ok(image.clone()),
        3 | 4 => {
            let code = if image.channels == 3 {
                imgproc::COLOR_RGB2GRAY
            } else {
                imgproc::COLOR_RGBA2GRAY
            };
            let mut gray = Mat::default();
            imgproc::cvt_color_def(&image.to_mat()?, &mut gray, code)?;
            Ok(Image::from_mat(&gray)?)
        }
        n => Err(CalibError::Invalid(format!(
            "cannot make a grey image of {n} channels"
        ))),
    }
}

fn invert(mat: &Mat) -> Result<Mat> {
    let mut out = Mat::default();
    opencv::core::bitwise_not_def(mat, &mut out)?;
    Ok(out)
}

fn clahe(mat: &Mat) -> Result<Mat> {
    let mut c = imgproc::create_clahe(3.0, Size::new(8, 8))?;
    let mut out = Mat::default();
    c.apply(mat, &mut out)?;
    Ok(out)
}

/// Blur lightly, then map the 1st..99th percentile onto 0..255.
fn stretched(gray: &Image<u8>) -> Result<Mat> {
    let mut blurred = Mat::default();
    imgproc::gaussian_blur_def(&gray.to_mat()?, &mut blurred, Size::new(5, 5), 1.0)?;
    let img = Image::<u8>::from_mat(&blurred)?;
    let mut hist = [0usize; 256];
    for v in &img.data {
        hist[*v as usize] += 1;
    }
    let n = img.data.len();
    let percentile = |q: f64| {
        let target = (q * n as f64) as usize;
        let mut acc = 0;
        for (v, h) in hist.iter().enumerate() {
            acc += h;
            if acc > target {
                return v as f64;
            }
        }
        255.0
    };
    let (lo, hi) = (percentile(0.01), percentile(0.99));
    let scale = if hi > lo { 255.0 / (hi - lo) } else { 1.0 };
    let data = img
        .data
        .iter()
        .map(|v| ((*v as f64 - lo) * scale).round().clamp(0.0, 255.0) as u8)
        .collect();
    Ok(Image::from_vec(img.width, img.height, 1, data)?.to_mat()?)
}

fn find_classic(mat: &Mat, board: &Board, normalize: bool) -> Result<Option<Vector<Point2f>>> {
    let mut corners = Vector::<Point2f>::new();
    let mut flags = calib3d::CALIB_CB_ADAPTIVE_THRESH | calib3d::CALIB_CB_FAST_CHECK;
    if normalize {
        flags |= calib3d::CALIB_CB_NORMALIZE_IMAGE;
    }
    let found = calib3d::find_chessboard_corners(mat, board.pattern_size(), &mut corners, flags)?;
    Ok((found && corners.len() == board.len()).then_some(corners))
}

fn find_sector(mat: &Mat, board: &Board, exhaustive: bool) -> Result<Option<Vector<Point2f>>> {
    let mut corners = Vector::<Point2f>::new();
    let flags = if exhaustive {
        calib3d::CALIB_CB_NORMALIZE_IMAGE
            | calib3d::CALIB_CB_EXHAUSTIVE
            | calib3d::CALIB_CB_ACCURACY
    } else {
        0
    };
    let found =
        calib3d::find_chessboard_corners_sb(mat, board.pattern_size(), &mut corners, flags)?;
    Ok((found && corners.len() == board.len()).then_some(corners))
}

/// Largest image side (pixels) the sector-based detector runs at; larger images are
/// downscaled for it and its corners refined at full resolution.
pub const SB_SIDE: usize = 1024;

/// Image sides (the larger of width and height, pixels) the search runs at, smallest first.
/// `findChessboardCorners` costs grow with the image and the board's size in pixels, and it
/// gets very slow on large, smooth boards, while a board with squares of about 10 px is found
/// reliably; so the search starts small and grows until the board is found. Images are also
/// searched at their own size, and small ones (up to 800 px) at up to twice it (a small board
/// in a 512x424 IR image). Corners are always refined at full resolution.
pub const SEARCH_SIDES: [usize; 4] = [400, 640, 1024, 1280];

/// The search scales of an image (see [`SEARCH_SIDES`]).
fn search_scales(width: usize, height: usize) -> Vec<f64> {
    let side = width.max(height);
    let largest = if side <= 800 {
        2 * side
    } else {
        side.min(1280)
    };
    let mut sides: Vec<usize> = SEARCH_SIDES
        .iter()
        .copied()
        .filter(|s| *s <= largest)
        .collect();
    if side <= largest {
        sides.push(side);
    }
    sides.sort_unstable();
    sides.dedup();
    sides.iter().map(|s| *s as f64 / side as f64).collect()
}

fn resized(mat: &Mat, scale: f64) -> Result<Mat> {
    if scale == 1.0 {
        return Ok(mat.try_clone()?);
    }
    let mut out = Mat::default();
    let interpolation = if scale < 1.0 {
        imgproc::INTER_AREA
    } else {
        imgproc::INTER_LINEAR
    };
    imgproc::resize(mat, &mut out, Size::new(0, 0), scale, scale, interpolation)?;
    Ok(out)
}

/// Corners found in an image scaled by `scale`, in the full-resolution image (pixel centres
/// at integers in both).
fn unscaled(corners: &Vector<Point2f>, scale: f64) -> Vector<Point2f> {
    corners
        .iter()
        .map(|p| {
            Point2f::new(
                ((p.x as f64 + 0.5) / scale - 0.5) as f32,
                ((p.y as f64 + 0.5) / scale - 0.5) as f32,
            )
        })
        .collect()
}

/// Smallest distance between neighbouring corners of the grid, pixels.
pub fn min_corner_spacing(board: &Board, corners: &[Point2<f64>]) -> f64 {
    let mut best = f64::INFINITY;
    for r in 0..board.rows {
        for c in 0..board.cols {
            let i = r * board.cols + c;
            if c + 1 < board.cols {
                best = best.min((corners[i + 1] - corners[i]).norm());
            }
            if r + 1 < board.rows {
                best = best.min((corners[i + board.cols] - corners[i]).norm());
            }
        }
    }
    best
}

fn refine(
    gray: &Mat,
    board: &Board,
    corners: Vector<Point2f>,
    options: &DetectOptions,
) -> Result<Option<Vec<Point2<f64>>>> {
    let raw = from_points2f(&corners);
    let spacing = min_corner_spacing(board, &raw);
    let half = ((0.45 * spacing).round() as i32).clamp(2, options.max_subpix_half_window.max(2));
    let mut refined = corners;
    let criteria = TermCriteria::new(
        TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
        40,
        1e-3,
    )?;
    imgproc::corner_sub_pix(
        gray,
        &mut refined,
        Size::new(half, half),
        Size::new(-1, -1),
        criteria,
    )?;
    let out = from_points2f(&refined);
    // A corner that ran off by more than its window did not converge on a corner.
    let moved_too_far = raw
        .iter()
        .zip(out.iter())
        .any(|(a, b)| !(b.x.is_finite() && b.y.is_finite()) || (a - b).norm() > half as f64);
    Ok((!moved_too_far).then_some(out))
}

/// The corners form a smooth grid: along every row and column, each corner is near the
/// midpoint of its two neighbours (perspective and lens distortion change the spacing only
/// gradually; within 40% of the local spacing). Rejects detections that skipped a row or took
/// the plate's outer edge for a corner (seen on steeply tilted hollow boards).
pub fn is_regular_grid(board: &Board, corners: &[Point2<f64>]) -> bool {
    let at = |r: usize, c: usize| corners[r * board.cols + c];
    let ok = |a: Point2<f64>, b: Point2<f64>, c: Point2<f64>| {
        let spacing = 0.5 * ((b - a).norm() + (c - b).norm());
        (a.coords + c.coords - 2.0 * b.coords).norm() <= 0.4 * spacing
    };
    let rows_ok = (0..board.rows).all(|r| {
        (1..board.cols.saturating_sub(1)).all(|c| ok(at(r, c - 1), at(r, c), at(r, c + 1)))
    });
    let cols_ok = (0..board.cols).all(|c| {
        (1..board.rows.saturating_sub(1)).all(|r| ok(at(r - 1, c), at(r, c), at(r + 1, c)))
    });
    corners.len() == board.len() && rows_ok && cols_ok
}

fn inside(gray: &Image<u8>, corners: &[Point2<f64>]) -> bool {
    corners.iter().all(|p| {
        p.x >= 0.0
            && p.y >= 0.0
            && p.x <= (gray.width - 1) as f64
            && p.y <= (gray.height - 1) as f64
    })
}

/// Put the first corner nearer the image's top-left corner (one of the two valid orders).
pub fn canonical_order(board: &Board, corners: Vec<Point2<f64>>) -> Vec<Point2<f64>> {
    match (corners.first(), corners.last()) {
        (Some(a), Some(b)) if a.x + a.y > b.x + b.y => board.reversed(&corners),
        _ => corners,
    }
}

/// Find the complete board in an 8-bit grey image; `None` when no attempt finds every corner.
pub fn detect_board(
    gray: &Image<u8>,
    board: &Board,
    options: &DetectOptions,
) -> Result<Option<Detection>> {
    if gray.channels != 1 {
        return Err(CalibError::Invalid(format!(
            "detect_board needs a grey image, got {} channels",
            gray.channels
        )));
    }
    let original = gray.to_mat()?;
    let scales = search_scales(gray.width, gray.height);
    let side = gray.width.max(gray.height);
    let sb_scale = (SB_SIDE as f64 / side as f64).min(1.0);
    let accept = |corners: Vector<Point2f>,
                  scale: f64,
                  method: DetectionMethod|
     -> Result<Option<Detection>> {
        let Some(points) = refine(&original, board, unscaled(&corners, scale), options)? else {
            return Ok(None);
        };
        if !inside(gray, &points) || !is_regular_grid(board, &points) {
            return Ok(None);
        }
        Ok(Some(Detection {
            corners: canonical_order(board, points),
            method,
        }))
    };
    // The classic detector on an image variant, at each search scale, without and then with
    // histogram normalisation (which is slow on large smooth boards, so it comes second).
    let try_classic = |variant: &Mat, method: DetectionMethod| -> Result<Option<Detection>> {
        for &scale in &scales {
            let img = resized(variant, scale)?;
            for normalize in [false, true] {
                if let Some(c) = find_classic(&img, board, normalize)? {
                    if let Some(d) = accept(c, scale, method)? {
                        return Ok(Some(d));
                    }
                }
            }
        }
        Ok(None)
    };
    let try_sector = |variant: &Mat, method: DetectionMethod, exhaustive: bool| match find_sector(
        &resized(variant, sb_scale)?,
        board,
        exhaustive,
    )? {
        Some(c) => accept(c, sb_scale, method),
        None => Ok(None),
    };
    if let Some(d) = try_sector(&original, DetectionMethod::SectorBased, false)? {
        return Ok(Some(d));
    }
    if let Some(d) = try_classic(&original, DetectionMethod::Plain)? {
        return Ok(Some(d));
    }
    if !options.fallbacks {
        return Ok(None);
    }
    let inverted = invert(&original)?;
    if let Some(d) = try_classic(&inverted, DetectionMethod::Inverted)? {
        return Ok(Some(d));
    }
    let enhanced = clahe(&original)?;
    if let Some(d) = try_classic(&enhanced, DetectionMethod::Clahe)? {
        return Ok(Some(d));
    }
    if let Some(d) = try_classic(&invert(&enhanced)?, DetectionMethod::ClaheInverted)? {
        return Ok(Some(d));
    }
    let stretch = stretched(gray)?;
    if let Some(d) = try_classic(&stretch, DetectionMethod::Stretched)? {
        return Ok(Some(d));
    }
    if let Some(d) = try_classic(&invert(&stretch)?, DetectionMethod::StretchedInverted)? {
        return Ok(Some(d));
    }
    if let Some(d) = try_sector(&original, DetectionMethod::SectorBasedExhaustive, true)? {
        return Ok(Some(d));
    }
    try_sector(
        &inverted,
        DetectionMethod::SectorBasedExhaustiveInverted,
        true,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{render_board, RenderOptions};
    use nalgebra::{Translation3, UnitQuaternion};
    use rdh_core::{Distortion, PinholeCamera, Pose};

    fn camera() -> PinholeCamera {
        PinholeCamera::new(
            320,
            240,
            [300.0, 301.0, 161.3, 118.7],
            Distortion::from_array([-0.12, 0.05, 0.0, 0.0, 0.0]),
        )
    }

    fn pose() -> Pose {
        Pose::from_parts(
            Translation3::new(-0.09, -0.05, 0.42),
            UnitQuaternion::from_euler_angles(0.25, -0.2, 0.12),
        )
    }

    fn truth(board: &Board, cam: &PinholeCamera, cam_from_board: &Pose) -> Vec<Point2<f64>> {
        board
            .object_points()
            .iter()
            .map(|p| cam.project(&(cam_from_board * p)).unwrap())
            .collect()
    }

    /// Largest distance to the truth, allowing either of the two valid orders.
    fn error(board: &Board, found: &[Point2<f64>], truth: &[Point2<f64>]) -> f64 {
        let max = |a: &[Point2<f64>]| {
            a.iter()
                .zip(truth)
                .map(|(p, q)| (p - q).norm())
                .fold(0.0, f64::max)
        };
        max(found).min(max(&board.reversed(found)))
    }

    #[test]
    fn finds_plain_inverted_low_contrast_and_blurred_boards() {
        let board = Board::paper();
        let (cam, pose) = (camera(), pose());
        let t = truth(&board, &cam, &pose);
        let cases = [
            ("plain", RenderOptions::default(), DetectionMethod::Plain),
            (
                "inverted",
                RenderOptions {
                    inverted: true,
                    ..Default::default()
                },
                DetectionMethod::Plain,
            ),
            (
                "low contrast",
                RenderOptions {
                    dark: 118.0,
                    bright: 136.0,
                    noise: 1.5,
                    ..Default::default()
                },
                DetectionMethod::Plain,
            ),
            (
                "blurred",
                RenderOptions {
                    blur_sigma: 2.0,
                    ..Default::default()
                },
                DetectionMethod::Plain,
            ),
        ];
        for (name, opts, _) in cases {
            let img = render_board(&cam, &pose, &board, &opts).unwrap();
            let d = detect_board(&img, &board, &DetectOptions::default())
                .unwrap()
                .unwrap_or_else(|| panic!("{name}: not found"));
            assert_eq!(d.corners.len(), 18);
            let e = error(&board, &d.corners, &t);
            assert!(e < 0.25, "{name}: corner error {e} px ({:?})", d.method);
            assert!(d.corners[0].x + d.corners[0].y < d.corners[17].x + d.corners[17].y);
        }
    }

    #[test]
    fn partial_board_is_not_found() {
        let board = Board::paper();
        let cam = camera();
        // Shift the board so its right part leaves the image.
        let pose = Pose::from_parts(
            Translation3::new(0.13, -0.03, 0.45),
            UnitQuaternion::identity(),
        );
        let img = render_board(&cam, &pose, &board, &RenderOptions::default()).unwrap();
        assert!(detect_board(&img, &board, &DetectOptions::default())
            .unwrap()
            .is_none());
        let blank = Image::<u8>::new(320, 240, 1);
        assert!(detect_board(&blank, &board, &DetectOptions::default())
            .unwrap()
            .is_none());
    }

    #[test]
    fn search_scales_grow_from_small_copies() {
        let s = |w, h| {
            search_scales(w, h)
                .iter()
                .map(|s| (s * w.max(h) as f64).round() as usize)
                .collect::<Vec<_>>()
        };
        assert_eq!(s(512, 424), vec![400, 512, 640, 1024]);
        assert_eq!(s(1024, 768), vec![400, 640, 1024]);
        assert_eq!(s(1920, 1080), vec![400, 640, 1024, 1280]);
        assert_eq!(s(320, 240), vec![320, 400, 640]);
    }

    #[test]
    fn grey_conversion_and_spacing() {
        let mut rgb = Image::<u8>::new(4, 2, 3);
        rgb.pixel_mut(1, 1).copy_from_slice(&[255, 255, 255]);
        let g = to_gray(&rgb).unwrap();
        assert_eq!((g.channels, g.at(1, 1), g.at(0, 0)), (1, 255, 0));
        assert!(to_gray(&Image::<u8>::new(2, 2, 2)).is_err());
        let board = Board::new(3, 2, 0.01).unwrap();
        let c: Vec<_> = (0..6)
            .map(|i| Point2::new((i % 3) as f64 * 10.0, (i / 3) as f64 * 7.0))
            .collect();
        assert_eq!(min_corner_spacing(&board, &c), 7.0);
    }
}
