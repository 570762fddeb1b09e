//! Plain row-major images and their conversion to and from OpenCV `Mat`s.
//!
//! An [`Image`] owns `width * height * channels` samples, row-major, channels interleaved.
//! Rust stages work on these; OpenCV calls borrow them as `Mat`s.

use crate::error::{CoreError, Result};
use opencv::core::Mat;
use opencv::prelude::*;

/// A row-major image with interleaved channels.
#[derive(Debug, Clone, PartialEq)]
pub struct Image<T> {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Samples per pixel.
    pub channels: usize,
    /// `width * height * channels` samples.
    pub data: Vec<T>,
}

/// 8-bit RGB.
pub type RgbImage = Image<u8>;
/// 8-bit single channel (thermal, masks).
pub type GrayImage = Image<u8>;
/// 16-bit depth in millimetres as stored in PNG files; 0 = no measurement.
pub type DepthMmImage = Image<u16>;
/// Depth in metres; 0 = no measurement.
pub type DepthImage = Image<f32>;

impl<T: Copy + Default> Image<T> {
    /// An image filled with `T::default()`.
    pub fn new(width: usize, height: usize, channels: usize) -> Self {
        Image {
            width,
            height,
            channels,
            data: vec![T::default(); width * height * channels],
        }
    }

    /// An image from its samples; errors when the length does not match the size.
    pub fn from_vec(width: usize, height: usize, channels: usize, data: Vec<T>) -> Result<Self> {
        if data.len() != width * height * channels {
            return Err(CoreError::Invalid(format!(
                "image {width}x{height}x{channels} needs {} samples, got {}",
                width * height * channels,
                data.len()
            )));
        }
        Ok(Image {
            width,
            height,
            channels,
            data,
        })
    }

    /// The samples of pixel (x, y).
    pub fn pixel(&self, x: usize, y: usize) -> &[T] {
        let i = (y * self.width + x) * self.channels;
        &self.data[i..i + self.channels]
    }

    /// The first sample of pixel (x, y) (the value of a single-channel image).
    pub fn at(&self, x: usize, y: usize) -> T {
        self.data[(y * self.width + x) * self.channels]
    }

    /// Mutable samples of pixel (x, y).
    pub fn pixel_mut(&mut self, x: usize, y: usize) -> &mut [T] {
        let i = (y * self.width + x) * self.channels;
        &mut self.data[i..i + self.channels]
    }

    /// `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }
}

impl<T: opencv::core::DataType + Copy + Default> Image<T> {
    /// Copy into an OpenCV `Mat` (rows = height, cols = width, `channels` channels).
    pub fn to_mat(&self) -> Result<Mat> {
        let flat = Mat::from_slice(&self.data)?;
        let shaped = flat.reshape(self.channels as i32, self.height as i32)?;
        Ok(shaped.try_clone()?)
    }

    /// Copy out of an OpenCV `Mat` whose depth matches `T`.
    pub fn from_mat(mat: &Mat) -> Result<Self> {
        let channels = mat.channels() as usize;
        let (width, height) = (mat.cols() as usize, mat.rows() as usize);
        let owned;
        let continuous = if mat.is_continuous() {
            mat
        } else {
            owned = mat.try_clone()?;
            &owned
        };
        let single = continuous.reshape(1, 0)?;
        let data = single.data_typed::<T>()?.to_vec();
        Image::from_vec(width, height, channels, data)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mat_round_trip_keeps_layout() {
        let mut img = RgbImage::new(4, 3, 3);
        img.pixel_mut(2, 1).copy_from_slice(&[10, 20, 30]);
        let mat = img.to_mat().unwrap();
        assert_eq!((mat.rows(), mat.cols(), mat.channels()), (3, 4, 3));
        let px = mat.at_2d::<opencv::core::Vec3b>(1, 2).unwrap();
        assert_eq!((px[0], px[1], px[2]), (10, 20, 30));
        assert_eq!(RgbImage::from_mat(&mat).unwrap(), img);
        let depth = DepthMmImage::from_vec(2, 2, 1, vec![1, 2, 3, 65000]).unwrap();
        assert_eq!(
            DepthMmImage::from_mat(&depth.to_mat().unwrap()).unwrap(),
            depth
        );
    }

    #[test]
    fn wrong_length_is_an_error() {
        assert!(GrayImage::from_vec(3, 3, 1, vec![0; 8]).is_err());
    }
}
