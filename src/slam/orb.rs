//! ORB features for tracking (paper §2.2): the C++ extractor and a brute-force matcher.
//!
//! The extractor follows ORB-SLAM2's design (8-level pyramid of scale 1.2, FAST per ~30-px cell
//! with thresholds 20 then 7, quadtree-uniform selection to ORB-SLAM2's per-level budget,
//! intensity-centroid orientation over a disc of radius 15, 256-bit steered BRIEF with the
//! project's own test pairs) and adds a static mask: no keypoint's orientation or descriptor
//! patch touches a masked pixel (checked at every level with a conservatively downscaled and
//! dilated mask), and the budget of masked cells goes to unmasked ones. Output is
//! deterministic. Keypoints are in level-0 pixels; descriptors are 32 bytes each.

use super::SlamError;
use crate::ffi;

/// Bytes per ORB descriptor (256 bits).
pub const DESCRIPTOR_BYTES: usize = 32;

/// Extractor settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbSettings {
    /// Total keypoint budget over all levels (1..=100000).
    pub n_features: i32,
    /// Scale between consecutive pyramid levels, in (1, 4].
    pub scale_factor: f64,
    /// Pyramid levels (1..=32).
    pub n_levels: i32,
    /// FAST threshold tried first in each cell (1..=254).
    pub ini_fast_threshold: i32,
    /// FAST threshold for cells where the first found nothing (1..=ini).
    pub min_fast_threshold: i32,
    /// Edge of a FAST detection cell, level pixels (8..=1000).
    pub cell_size: i32,
}

impl Default for OrbSettings {
    /// ORB-SLAM2's RGB-D defaults: 1000 features, scale 1.2, 8 levels, FAST 20 / 7, 30-px cells.
    fn default() -> Self {
        Self {
            n_features: 1000,
            scale_factor: 1.2,
            n_levels: 8,
            ini_fast_threshold: 20,
            min_fast_threshold: 7,
            cell_size: 30,
        }
    }
}

impl From<&OrbSettings> for ffi::OrbSettings {
    fn from(s: &OrbSettings) -> Self {
        Self {
            n_features: s.n_features,
            scale_factor: s.scale_factor,
            n_levels: s.n_levels,
            ini_fast_threshold: s.ini_fast_threshold,
            min_fast_threshold: s.min_fast_threshold,
            cell_size: s.cell_size,
        }
    }
}

/// One ORB keypoint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbKeypoint {
    /// Column, level-0 pixels.
    pub x: f32,
    /// Row, level-0 pixels.
    pub y: f32,
    /// Pyramid level it was detected at.
    pub level: i32,
    /// Intensity-centroid orientation, radians in [0, 2 pi) (x right, y down).
    pub angle: f32,
    /// FAST score.
    pub response: f32,
    /// Diameter of the descriptor patch, level-0 pixels (31 x scale^level).
    pub size: f32,
}

impl From<&ffi::OrbKeypoint> for OrbKeypoint {
    fn from(k: &ffi::OrbKeypoint) -> Self {
        Self {
            x: k.x,
            y: k.y,
            level: k.level,
            angle: k.angle,
            response: k.response,
            size: k.size,
        }
    }
}

/// Brute-force matching options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MatchOptions {
    /// Largest accepted Hamming distance (0..=256).
    pub max_distance: i32,
    /// Ratio test: keep when best < ratio x second best; <= 0 disables it.
    pub ratio: f32,
    /// Keep only mutual nearest neighbours.
    pub cross_check: bool,
    /// The paper's rejection: keep distance <= max(2 d_min, `min_distance_floor`), d_min the
    /// smallest distance among the matches.
    pub min_distance_rejection: bool,
    /// Floor of the 2x-minimum-distance threshold.
    pub min_distance_floor: i32,
}

impl Default for MatchOptions {
    /// Distance <= 100, ratio 0.8, no cross check, no 2x-minimum-distance rejection (floor 30).
    fn default() -> Self {
        Self {
            max_distance: 100,
            ratio: 0.8,
            cross_check: false,
            min_distance_rejection: false,
            min_distance_floor: 30,
        }
    }
}

impl From<&MatchOptions> for ffi::MatchOptions {
    fn from(o: &MatchOptions) -> Self {
        Self {
            max_distance: o.max_distance,
            ratio: o.ratio,
            cross_check: o.cross_check,
            min_distance_rejection: o.min_distance_rejection,
            min_distance_floor: o.min_distance_floor,
        }
    }
}

/// One descriptor match.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DescriptorMatch {
    /// Index into the query descriptors.
    pub query: usize,
    /// Index into the train descriptors.
    pub train: usize,
    /// Hamming distance.
    pub distance: u32,
}

/// Keypoints with their descriptors (`descriptors.len() == 32 * keypoints.len()`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OrbFeatures {
    /// Keypoints, level by level, strongest first within a level.
    pub keypoints: Vec<OrbKeypoint>,
    /// 32 bytes per keypoint, in keypoint order.
    pub descriptors: Vec<u8>,
}

impl OrbFeatures {
    /// Number of keypoints.
    pub fn len(&self) -> usize {
        self.keypoints.len()
    }

    /// Whether there are no keypoints.
    pub fn is_empty(&self) -> bool {
        self.keypoints.is_empty()
    }

    /// The descriptor of keypoint `i`, if it exists.
    pub fn descriptor(&self, i: usize) -> Option<&[u8]> {
        self.descriptors
            .get(i * DESCRIPTOR_BYTES..(i + 1) * DESCRIPTOR_BYTES)
    }
}

/// Extract ORB features from a row-major `width` x `height` grey image.
///
/// `mask` is `None` or a buffer of the same size, non-zero = masked (255 = person).
/// Errors: buffer sizes that do not match `width` x `height`, a zero size, bad settings.
pub fn extract_orb(
    gray: &[u8],
    width: usize,
    height: usize,
    mask: Option<&[u8]>,
    settings: &OrbSettings,
) -> Result<OrbFeatures, SlamError> {
    let f = ffi::extract_orb(gray, width, height, mask.unwrap_or(&[]), &settings.into())?;
    Ok(OrbFeatures {
        keypoints: f.keypoints.iter().map(OrbKeypoint::from).collect(),
        descriptors: f.descriptors,
    })
}

/// Match `query` descriptors to `train` descriptors by brute-force Hamming distance (sorted by
/// query index). Errors: a buffer whose length is not a multiple of 32, bad options.
pub fn match_descriptors(
    query: &[u8],
    train: &[u8],
    options: &MatchOptions,
) -> Result<Vec<DescriptorMatch>, SlamError> {
    let matches = ffi::match_descriptors(query, train, &options.into())?;
    Ok(matches
        .iter()
        .map(|m| DescriptorMatch {
            query: m.query,
            train: m.train,
            distance: m.distance.unsigned_abs(),
        })
        .collect())
}

/// Hamming distance of two descriptors (bits that differ over the shorter length).
pub fn hamming(a: &[u8], b: &[u8]) -> u32 {
    a.iter().zip(b).map(|(x, y)| (x ^ y).count_ones()).sum()
}
