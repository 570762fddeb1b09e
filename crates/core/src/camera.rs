//! The pinhole camera with OpenCV's Brown–Conrady distortion.
//!
//! Model (identical to OpenCV's `projectPoints` with five coefficients): a point
//! `p_in_cam = (X, Y, Z)` with `Z > 0` has normalised coordinates `x = X/Z, y = Y/Z`;
//! with `r² = x² + y²`,
//!
//! ```text
//! radial = 1 + k1 r² + k2 r⁴ + k3 r⁶
//! x_d = x radial + 2 p1 x y + p2 (r² + 2x²)
//! y_d = y radial + p1 (r² + 2y²) + 2 p2 x y
//! u = fx x_d + cx,  v = fy y_d + cy
//! ```
//!
//! Pixel coordinates put the centre of the top-left pixel at (0, 0). Undistortion inverts the
//! model with Newton's method and reports failure instead of returning a wrong point (strong
//! distortion is not invertible far outside the image).

use crate::error::{CoreError, Result};
use crate::image::Image;
use nalgebra::{Matrix2, Matrix3, Point2, Point3, Vector2, Vector3};
use opencv::core::Mat;
use opencv::prelude::*;

/// Distortion coefficients in OpenCV's order (k1, k2, p1, p2, k3).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Distortion {
    /// Radial, r².
    pub k1: f64,
    /// Radial, r⁴.
    pub k2: f64,
    /// Tangential.
    pub p1: f64,
    /// Tangential.
    pub p2: f64,
    /// Radial, r⁶.
    pub k3: f64,
}

impl Distortion {
    /// No distortion.
    pub const NONE: Distortion = Distortion {
        k1: 0.0,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
    };

    /// The coefficients as OpenCV orders them.
    pub fn to_array(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// From OpenCV's order (k1, k2, p1, p2, k3).
    pub fn from_array(c: [f64; 5]) -> Self {
        Distortion {
            k1: c[0],
            k2: c[1],
            p1: c[2],
            p2: c[3],
            k3: c[4],
        }
    }

    /// True when every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        self.to_array().iter().all(|c| *c == 0.0)
    }

    /// Apply the distortion to normalised coordinates.
    pub fn distort(&self, n: Vector2<f64>) -> Vector2<f64> {
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        Vector2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Jacobian of [`Distortion::distort`] with respect to the normalised coordinates.
    pub fn distort_jacobian(&self, n: Vector2<f64>) -> Matrix2<f64> {
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        // d radial / d r²
        let d_radial = self.k1 + r2 * (2.0 * self.k2 + 3.0 * r2 * self.k3);
        let dxd_dx = radial + 2.0 * x * x * d_radial + 2.0 * self.p1 * y + 6.0 * self.p2 * x;
        let dxd_dy = 2.0 * x * y * d_radial + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dyd_dx = 2.0 * x * y * d_radial + 2.0 * self.p1 * x + 2.0 * self.p2 * y;
        let dyd_dy = radial + 2.0 * y * y * d_radial + 6.0 * self.p1 * y + 2.0 * self.p2 * x;
        Matrix2::new(dxd_dx, dxd_dy, dyd_dx, dyd_dy)
    }

    /// Invert the distortion by Newton's method; `None` if it does not converge.
    pub fn undistort(&self, distorted: Vector2<f64>) -> Option<Vector2<f64>> {
        if self.is_zero() {
            return Some(distorted);
        }
        let mut n = distorted;
        for _ in 0..50 {
            let residual = self.distort(n) - distorted;
            if residual.norm() < 1e-14 {
                return Some(n);
            }
            let step = self.distort_jacobian(n).try_inverse()? * residual;
            n -= step;
            if !n.x.is_finite() || !n.y.is_finite() {
                return None;
            }
        }
        ((self.distort(n) - distorted).norm() < 1e-10).then_some(n)
    }
}

/// A pinhole camera with intrinsics, distortion and image size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeCamera {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Lens distortion.
    pub distortion: Distortion,
}

impl PinholeCamera {
    /// A camera from intrinsics, distortion and size.
    pub fn new(
        width: usize,
        height: usize,
        [fx, fy, cx, cy]: [f64; 4],
        distortion: Distortion,
    ) -> Self {
        PinholeCamera {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            distortion,
        }
    }

    /// The intrinsic matrix K.
    pub fn k_matrix(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// The same camera without distortion (the target of image undistortion).
    pub fn undistorted(&self) -> PinholeCamera {
        PinholeCamera {
            distortion: Distortion::NONE,
            ..*self
        }
    }

    /// The same camera for images scaled by `factor` (e.g. 0.5 renders half-size images).
    pub fn scaled(&self, factor: f64) -> PinholeCamera {
        // Pixel centres sit at integers, so the principal point scales about -0.5.
        let scale_c = |c: f64| (c + 0.5) * factor - 0.5;
        PinholeCamera {
            width: ((self.width as f64) * factor).round() as usize,
            height: ((self.height as f64) * factor).round() as usize,
            fx: self.fx * factor,
            fy: self.fy * factor,
            cx: scale_c(self.cx),
            cy: scale_c(self.cy),
            distortion: self.distortion,
        }
    }

    /// Pixel of distorted normalised coordinates.
    fn pixel_of(&self, d: Vector2<f64>) -> Point2<f64> {
        Point2::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy)
    }

    /// Project a point in the camera frame; `None` when it is not in front of the camera.
    /// The pixel may lie outside the image; see [`PinholeCamera::contains`].
    pub fn project(&self, p_in_cam: &Point3<f64>) -> Option<Point2<f64>> {
        if p_in_cam.z <= 0.0 {
            return None;
        }
        let n = Vector2::new(p_in_cam.x / p_in_cam.z, p_in_cam.y / p_in_cam.z);
        Some(self.pixel_of(self.distortion.distort(n)))
    }

    /// True when the pixel lies inside the image (pixel centres 0..width-1, with half a pixel
    /// of margin on each side).
    pub fn contains(&self, pixel: &Point2<f64>) -> bool {
        pixel.x >= -0.5
            && pixel.y >= -0.5
            && pixel.x < self.width as f64 - 0.5
            && pixel.y < self.height as f64 - 0.5
    }

    /// Undistorted normalised coordinates (x, y) of a pixel, i.e. the ray (x, y, 1).
    pub fn normalized(&self, pixel: &Point2<f64>) -> Option<Vector2<f64>> {
        let d = Vector2::new((pixel.x - self.cx) / self.fx, (pixel.y - self.cy) / self.fy);
        self.distortion.undistort(d)
    }

    /// The 3D point seen at `pixel` at depth `z` (metres along the optical axis).
    pub fn unproject(&self, pixel: &Point2<f64>, z: f64) -> Option<Point3<f64>> {
        let n = self.normalized(pixel)?;
        Some(Point3::new(n.x * z, n.y * z, z))
    }

    /// The unit ray through `pixel`.
    pub fn bearing(&self, pixel: &Point2<f64>) -> Option<Vector3<f64>> {
        let n = self.normalized(pixel)?;
        Some(Vector3::new(n.x, n.y, 1.0).normalize())
    }

    /// Where a distorted pixel lands in the undistorted image of [`PinholeCamera::undistorted`].
    pub fn undistort_pixel(&self, pixel: &Point2<f64>) -> Option<Point2<f64>> {
        let n = self.normalized(pixel)?;
        Some(self.pixel_of(n))
    }

    /// Where a pixel of the undistorted image lands in the distorted (raw) image.
    pub fn distort_pixel(&self, ideal: &Point2<f64>) -> Point2<f64> {
        let n = Vector2::new((ideal.x - self.cx) / self.fx, (ideal.y - self.cy) / self.fy);
        self.pixel_of(self.distortion.distort(n))
    }

    /// K as an OpenCV 3x3 `CV_64F` matrix.
    pub fn k_mat(&self) -> Result<Mat> {
        let k = self.k_matrix();
        let rows: Vec<[f64; 3]> = (0..3).map(|r| [k[(r, 0)], k[(r, 1)], k[(r, 2)]]).collect();
        Ok(Mat::from_slice_2d(&rows)?)
    }

    /// The distortion as an OpenCV 1x5 `CV_64F` matrix.
    pub fn distortion_mat(&self) -> Result<Mat> {
        Ok(Mat::from_slice(&self.distortion.to_array())?.try_clone()?)
    }

    /// Undistort a whole image with OpenCV (`cv::undistort`, bilinear), keeping K.
    /// The result is the image the camera would see without lens distortion.
    pub fn undistort_image(&self, image: &Image<u8>) -> Result<Image<u8>> {
        if image.size() != (self.width, self.height) {
            return Err(CoreError::Invalid(format!(
                "image is {}x{}, camera is {}x{}",
                image.width, image.height, self.width, self.height
            )));
        }
        let src = image.to_mat()?;
        let mut dst = Mat::default();
        let k = self.k_mat()?;
        opencv::calib3d::undistort(&src, &mut dst, &k, &self.distortion_mat()?, &k)?;
        Image::from_mat(&dst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use opencv::core::{Point2d, Point3d, Vector};

    /// The paper's depth (IR) camera of the Kinect V2, with small tangential terms
    /// added so every coefficient is exercised.
    fn kinect_depth() -> PinholeCamera {
        PinholeCamera::new(
            512,
            424,
            [369.9308, 369.9018, 252.9202, 200.1057],
            Distortion::from_array([-0.0619, 1.1407, 0.0012, -0.0008, 0.05]),
        )
    }

    fn grid_points() -> Vec<Point3<f64>> {
        let mut pts = Vec::new();
        for i in -5i32..=5 {
            for j in -4..=4 {
                let z = 0.8 + 0.37 * (i + j).rem_euclid(5) as f64;
                pts.push(Point3::new(0.06 * i as f64 * z, 0.06 * j as f64 * z, z));
            }
        }
        pts
    }

    #[test]
    fn projection_equals_opencv_project_points() {
        let cam = kinect_depth();
        let pts = grid_points();
        let object: Vector<Point3d> = pts.iter().map(|p| Point3d::new(p.x, p.y, p.z)).collect();
        let mut image: Vector<Point2d> = Vector::new();
        let zero = Mat::from_slice(&[0.0f64; 3]).unwrap().try_clone().unwrap();
        opencv::calib3d::project_points_def(
            &object,
            &zero,
            &zero,
            &cam.k_mat().unwrap(),
            &cam.distortion_mat().unwrap(),
            &mut image,
        )
        .unwrap();
        for (p, q) in pts.iter().zip(image.iter()) {
            let ours = cam.project(p).unwrap();
            assert!((ours.x - q.x).abs() < 1e-9 && (ours.y - q.y).abs() < 1e-9);
        }
    }

    #[test]
    fn project_unproject_round_trip() {
        let cam = kinect_depth();
        for p in grid_points() {
            let px = cam.project(&p).unwrap();
            let back = cam.unproject(&px, p.z).unwrap();
            assert!((back - p).norm() < 1e-9, "{p:?} -> {px:?} -> {back:?}");
        }
        assert!(cam.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn undistort_pixel_matches_opencv_undistort_points() {
        let cam = kinect_depth();
        let pixels: Vec<Point2<f64>> = (0..12)
            .flat_map(|i| {
                (0..10).map(move |j| Point2::new(i as f64 * 42.0 + 10.0, j as f64 * 41.0 + 12.0))
            })
            .collect();
        let src: Vector<Point2d> = pixels.iter().map(|p| Point2d::new(p.x, p.y)).collect();
        let mut dst: Vector<Point2d> = Vector::new();
        let k = cam.k_mat().unwrap();
        // Many iterations so OpenCV's fixed-point iteration converges as far as ours.
        let criteria = opencv::core::TermCriteria::new(3, 200, 1e-14).unwrap();
        opencv::calib3d::undistort_points_iter(
            &src,
            &mut dst,
            &k,
            &cam.distortion_mat().unwrap(),
            &opencv::core::no_array(),
            &k,
            criteria,
        )
        .unwrap();
        for (p, q) in pixels.iter().zip(dst.iter()) {
            let ours = cam.undistort_pixel(p).unwrap();
            assert!(
                (ours.x - q.x).abs() < 1e-4 && (ours.y - q.y).abs() < 1e-4,
                "{p:?}: {ours:?} vs {q:?}"
            );
            let again = cam.distort_pixel(&ours);
            assert!((again - p).norm() < 1e-8);
        }
    }

    #[test]
    fn undistort_image_recovers_the_ideal_image() {
        // A smooth pattern rendered through the lens, then undistorted by OpenCV, must match
        // the pattern rendered by the ideal camera.
        let cam = PinholeCamera::new(
            160,
            120,
            [120.0, 121.0, 79.3, 60.2],
            Distortion::from_array([-0.25, 0.08, 0.001, -0.0005, 0.0]),
        );
        let pattern = |p: Point2<f64>| 127.5 + 100.0 * (p.x / 9.0).sin() * (p.y / 11.0).cos();
        let mut raw = Image::<u8>::new(cam.width, cam.height, 1);
        for y in 0..cam.height {
            for x in 0..cam.width {
                let ideal = cam
                    .undistort_pixel(&Point2::new(x as f64, y as f64))
                    .unwrap();
                raw.pixel_mut(x, y)[0] = pattern(ideal).round() as u8;
            }
        }
        let und = cam.undistort_image(&raw).unwrap();
        let (mut err, mut n) = (0.0, 0);
        for y in 10..cam.height - 10 {
            for x in 10..cam.width - 10 {
                err += (und.at(x, y) as f64 - pattern(Point2::new(x as f64, y as f64))).abs();
                n += 1;
            }
        }
        let mean = err / n as f64;
        assert!(mean < 2.5, "mean absolute error {mean} grey levels");
    }

    #[test]
    fn scaling_keeps_the_ray_of_a_pixel_centre() {
        let cam = kinect_depth();
        let half = cam.scaled(0.5);
        assert_eq!((half.width, half.height), (256, 212));
        let p = Point3::new(0.3, -0.2, 2.0);
        let full = cam.project(&p).unwrap();
        let small = half.project(&p).unwrap();
        assert!(((full.x + 0.5) * 0.5 - 0.5 - small.x).abs() < 1e-9);
    }
}
