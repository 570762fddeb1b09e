//! Resampling the registered RDH images from the distorted depth camera onto the ideal pinhole
//! camera with the same intrinsics, which the SLAM core assumes (ORB-SLAM2 instead undistorts
//! keypoints; resampling here keeps the core free of distortion models).
//!
//! The maps are built once: every ideal pixel goes through the depth camera's distortion to a
//! source pixel. `cv::remap` resamples grey bilinearly and depth, colour (for the dense map) and
//! masks by nearest neighbour (interpolating depth across an edge would invent surfaces). A
//! camera without distortion is passed through untouched.

use crate::error::Result;
use crate::{Image, PinholeCamera};
use nalgebra::Point2;
use opencv::core::{Mat, Scalar, BORDER_CONSTANT};
use opencv::imgproc::{remap, INTER_LINEAR, INTER_NEAREST};

/// Remap tables of one camera.
pub struct Undistorter {
    maps: Option<(Mat, Mat)>,
    width: usize,
    height: usize,
}

impl std::fmt::Debug for Undistorter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Undistorter")
            .field("identity", &self.maps.is_none())
            .field("width", &self.width)
            .field("height", &self.height)
            .finish()
    }
}

impl Undistorter {
    /// Tables for `camera` (its own size and intrinsics, distortion removed).
    pub fn new(camera: &PinholeCamera) -> Result<Self> {
        let (width, height) = (camera.width, camera.height);
        if camera.distortion.is_zero() {
            return Ok(Self {
                maps: None,
                width,
                height,
            });
        }
        let mut map_x = Image::<f32>::new(width, height, 1);
        let mut map_y = Image::<f32>::new(width, height, 1);
        for v in 0..height {
            for u in 0..width {
                let src = camera.distort_pixel(&Point2::new(u as f64, v as f64));
                map_x.data[v * width + u] = src.x as f32;
                map_y.data[v * width + u] = src.y as f32;
            }
        }
        Ok(Self {
            maps: Some((map_x.to_mat()?, map_y.to_mat()?)),
            width,
            height,
        })
    }

    /// Whether the camera has no distortion (images pass through).
    pub fn is_identity(&self) -> bool {
        self.maps.is_none()
    }

    fn apply<T: opencv::core::DataType + Copy + Default>(
        &self,
        data: Vec<T>,
        channels: usize,
        interpolation: i32,
    ) -> Result<Vec<T>> {
        let Some((map_x, map_y)) = &self.maps else {
            return Ok(data);
        };
        let src = Image::from_vec(self.width, self.height, channels, data)?.to_mat()?;
        let mut dst = Mat::default();
        remap(
            &src,
            &mut dst,
            map_x,
            map_y,
            interpolation,
            BORDER_CONSTANT,
            Scalar::all(0.0),
        )?;
        Ok(Image::<T>::from_mat(&dst)?.data)
    }

    /// Grey image, bilinear; pixels mapped from outside the image become 0.
    pub fn gray(&self, data: Vec<u8>) -> Result<Vec<u8>> {
        self.apply(data, 1, INTER_LINEAR)
    }

    /// A mask or label image, nearest neighbour; outside = 0.
    pub fn labels(&self, data: Vec<u8>) -> Result<Vec<u8>> {
        self.apply(data, 1, INTER_NEAREST)
    }

    /// Depth in metres, nearest neighbour; outside = 0 (no measurement).
    pub fn depth(&self, data: Vec<f32>) -> Result<Vec<f32>> {
        self.apply(data, 1, INTER_NEAREST)
    }

    /// Interleaved RGB (3 bytes a pixel), nearest neighbour like depth, so each ideal pixel's
    /// colour and depth come from the same source pixel (a dense-map point is never coloured
    /// with a blend across an edge); outside = black.
    pub fn rgb(&self, data: Vec<u8>) -> Result<Vec<u8>> {
        self.apply(data, 3, INTER_NEAREST)
    }
}
