//! Frames: the raw triple as recorded, and the RDH frame after registration.

use crate::image::{DepthImage, DepthMmImage, GrayImage, Image, RgbImage};

/// A thermal image as recorded, in the thermal camera's frame.
#[derive(Debug, Clone, PartialEq)]
pub enum ThermalImage {
    /// 8-bit grey video (the rig's polarity; a fixed range or the camera's AGC).
    Grey8(GrayImage),
    /// 16-bit radiometric counts (the rig's `thermal_kelvin_per_count` and offset).
    Counts16(Image<u16>),
}

impl ThermalImage {
    /// `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        match self {
            ThermalImage::Grey8(i) => i.size(),
            ThermalImage::Counts16(i) => i.size(),
        }
    }

    /// Samples per pixel.
    pub fn channels(&self) -> usize {
        match self {
            ThermalImage::Grey8(i) => i.channels,
            ThermalImage::Counts16(i) => i.channels,
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        match self {
            ThermalImage::Grey8(i) => i.data.len(),
            ThermalImage::Counts16(i) => i.data.len(),
        }
    }

    /// True when the image holds no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bits per sample (8 or 16).
    pub fn bits(&self) -> u32 {
        match self {
            ThermalImage::Grey8(_) => 8,
            ThermalImage::Counts16(_) => 16,
        }
    }
}

impl From<GrayImage> for ThermalImage {
    fn from(image: GrayImage) -> Self {
        ThermalImage::Grey8(image)
    }
}

impl From<Image<u16>> for ThermalImage {
    fn from(image: Image<u16>) -> Self {
        ThermalImage::Counts16(image)
    }
}

/// One associated frame as read from a sequence folder, each image in its own camera's frame.
#[derive(Debug, Clone)]
pub struct RawFrame {
    /// Index in the associated sequence.
    pub index: usize,
    /// The depth image's timestamp (the SLAM frame's time), seconds.
    pub timestamp: f64,
    /// Colour image, in the RGB camera.
    pub rgb: RgbImage,
    /// Depth in file units (see the rig's `depth_factor`), 0 = no measurement.
    pub depth: DepthMmImage,
    /// Thermal image, when the sequence has a thermal stream.
    pub thermal: Option<ThermalImage>,
}

/// An RDH frame: RGB, depth and thermal pixel-aligned in the depth camera's frame.
///
/// Pixels without a value are flagged in the validity masks (255 = valid) and hold 0; they are
/// never filled with guesses.
#[derive(Debug, Clone)]
pub struct RdhFrame {
    /// Seconds.
    pub timestamp: f64,
    /// Depth in metres, 0 = no measurement.
    pub depth: DepthImage,
    /// Colour sampled at each depth pixel.
    pub rgb: RgbImage,
    /// 255 where `rgb` holds a sampled colour.
    pub rgb_valid: GrayImage,
    /// Thermal grey value sampled at each depth pixel.
    pub thermal: GrayImage,
    /// 255 where `thermal` holds a sampled value (inside the thermal camera's view).
    pub thermal_valid: GrayImage,
}

impl RawFrame {
    /// Depth in metres, converting with `depth_factor` units per metre.
    pub fn depth_in_metres(&self, depth_factor: f64) -> DepthImage {
        let scale = 1.0 / depth_factor;
        DepthImage {
            width: self.depth.width,
            height: self.depth.height,
            channels: 1,
            data: self
                .depth
                .data
                .iter()
                .map(|d| (*d as f64 * scale) as f32)
                .collect(),
        }
    }
}
