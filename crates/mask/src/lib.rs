//! rdhslam human masks: where the people are in an RDH frame, from its registered thermal
//! image (paper §2.1).
//!
//! # Model
//!
//! People are warm; in the 8-bit thermal image they fall in a grey band (the paper's [22, 95]
//! in black-hot mode, hot = dark). Per frame, in the depth camera's frame:
//!
//! 1. **Coverage**: a pixel is *covered* when the registration sampled a thermal value for it
//!    (`thermal_valid`: it has depth, lies inside the thermal camera's view and is not
//!    occluded there). Pixels that are not covered are *unknown*: thermal says nothing there.
//!    The paper's FLIR T1040 sees only the centre of the Kinect's view (28x21° of 70x60°).
//! 2. **Bilateral filter** (OpenCV `bilateralFilter`) of the registered thermal image, with
//!    uncovered pixels set to the cold end first so they do not bleed into the band.
//! 3. **Threshold** to the grey band, given in black-hot grey values and mirrored
//!    (`255 - g`) for white-hot images, or, when [`MaskSettings::temperature_band`] is set, to a
//!    temperature band in °C through the calibration's grey→°C mapping; or, with
//!    [`MaskSettings::auto_band`], to a band chosen per frame from the thermal histogram for
//!    8-bit video of unknown gain ([`AutoBand`]). Radiometric images
//!    ([`Masker::compute_radiometric`]: registered 16-bit counts, `T = offset + k · count`)
//!    are thresholded in °C, with the default [`PersonBand`] (a margin above the scene's
//!    background up to 38 °C) or a fixed `temperature_band`; for the filter their
//!    temperatures are spread over 8-bit levels around the band (0.065 K per level for the
//!    default band).
//! 4. **Erode then dilate** (opening; OpenCV, rectangular kernels), restricted to covered pixels.
//!    Band pixels the thermal camera may see past something nearer than the depth camera's
//!    minimum range ([`DEPTH_MIN_RANGE`]: its ray there crosses depth holes) leave the band and
//!    become unknown: their warmth may be that near person's, seen by parallax (`occluder`).
//! 5. **Components** (OpenCV `connectedComponentsWithStats`, 8-connected); those smaller than
//!    [`MaskSettings::min_area`] pixels are dropped.
//! 6. **Depth growing** ([`GrowSettings`]): from each component's pixels a region grows over
//!    4-connected neighbours whose depth differs by at most `depth_step + depth_step_rel · z`,
//!    into unknown pixels (and covered pixels within 2 px of the component), while the 3D point
//!    stays inside a vertical-ish cylinder around the component (radius `radius` about the
//!    component's centroid in the camera's x–z plane, at most `max_height` along the camera's
//!    y axis). A person half inside the thermal view is thereby masked whole; the cylinder
//!    stops the region from leaking along the floor or a wall the person touches.
//! 7. **Shape check** (optional, [`ShapeCheck`]): a component whose grown region is shorter
//!    than `min_height` metres and does not touch the depth image's border is rejected as a
//!    warm object (monitor, lamp, radiator edge) rather than a person. Off by default (the
//!    paper has no such check); it reduces false positives on the `warm_distractors` preset.
//! 8. **Safety margin**: the person mask is dilated by [`MaskSettings::safety_margin`] pixels.
//!
//! The result has three states per pixel: [`PERSON`] (255), [`STATIC`] (0: covered and not a
//! person) and [`UNKNOWN`] (128: no thermal value; includes covered-view pixels without depth).
//! How SLAM treats unknown pixels is [`MaskSettings::unknown_policy`] ([`UnknownPolicy`]);
//! [`HumanMask::exclusion`] applies it for the static/exclude cases.
//!
//! Steps 2–5 run on the thermally covered pixels' bounding box only, and the bilateral filter
//! only where its output can change the band test (`band`); components, growing and the shape
//! check work from the growing queue (`grow`). The result equals the full-frame pipeline's.
//!
//! Assumptions: the camera is roughly upright (the camera's y axis is used as the vertical
//! for the growing cylinder and the height check); people are warmer than the background,
//! and only warm objects in the band can be confused with them.

mod band;
mod grow;
mod occluder;

use band::{BandScratch, Rect};
use grow::GrowInput;
use occluder::NearOccluderTest;
pub use occluder::DEPTH_MIN_RANGE;
use opencv::core::{Mat, Point, Size, BORDER_CONSTANT};
use opencv::imgproc;
use opencv::prelude::*;
use rdh_core::image::{GrayImage, Image, RgbImage};
use rdh_core::{RdhFrame, Rig, ThermalCamera, ThermalPolarity};

/// Mask value of a person pixel.
pub const PERSON: u8 = 255;
/// Mask value of a covered pixel that is not a person (static scene).
pub const STATIC: u8 = 0;
/// Mask value of a pixel without thermal coverage.
pub const UNKNOWN: u8 = 128;

/// Everything that can go wrong while computing a mask.
#[derive(Debug, thiserror::Error)]
pub enum MaskError {
    /// The frame's images do not match the rig's depth camera.
    #[error("the RDH frame's {image} is {found}, the depth camera is {expected}")]
    Size {
        /// Which image.
        image: &'static str,
        /// `WxH` of the depth camera.
        expected: String,
        /// `WxH(xC)` found.
        found: String,
    },
    /// Settings out of range.
    #[error("invalid mask settings: {0}")]
    Settings(String),
    /// A temperature band was asked for but the rig has no thermal calibration.
    #[error("a temperature band needs a thermal camera (grey→°C mapping) in the rig")]
    NoTemperatureMapping,
    /// Radiometric counts given to a rig whose thermal images are 8-bit, or the other way
    /// round.
    #[error("{0}")]
    Encoding(&'static str),
    /// A failure inside OpenCV.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// How SLAM treats pixels without thermal coverage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum UnknownPolicy {
    /// Use them as static (trust that nobody is outside the thermal view).
    Static,
    /// Do not use them at all (the paper's choice in effect: only the thermally covered centre).
    #[default]
    Exclude,
    /// Use only features there that pass a geometric consistency check against the map
    /// (e.g. reprojection / epipolar residual under the pose estimated from covered static
    /// features). Applied by SLAM; [`HumanMask::exclusion`] leaves these pixels usable.
    GeometricCheck,
}

/// Depth growing of person components (step 6 of the model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrowSettings {
    /// Largest depth step between neighbours, metres (default 0.06).
    pub depth_step: f32,
    /// Depth step growing with depth, metres per metre (default 0.03).
    pub depth_step_rel: f32,
    /// Radius of the cylinder around the component's centroid (camera x–z plane), metres
    /// (default 0.5).
    pub radius: f32,
    /// Largest extent of the grown region along the camera's y axis, metres (default 2.1).
    pub max_height: f32,
}

impl Default for GrowSettings {
    fn default() -> Self {
        GrowSettings {
            depth_step: 0.06,
            depth_step_rel: 0.03,
            radius: 0.5,
            max_height: 2.1,
        }
    }
}

/// Rejection of warm non-person objects (step 7 of the model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeCheck {
    /// Shortest plausible person (grown region's extent along the camera's y axis), metres
    /// (default 0.8: a seated person's visible upper body is taller than a monitor, lamp or
    /// radiator).
    pub min_height: f32,
}

impl Default for ShapeCheck {
    fn default() -> Self {
        ShapeCheck { min_height: 0.8 }
    }
}

/// The settings of the human mask. Defaults are the paper's where it gives one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaskSettings {
    /// Bilateral filter diameter in pixels; 0 turns the filter off (default 5).
    pub bilateral_diameter: i32,
    /// Bilateral filter range sigma, grey levels (default 20).
    pub bilateral_sigma_color: f64,
    /// Bilateral filter spatial sigma, pixels (default 3).
    pub bilateral_sigma_space: f64,
    /// Person band in black-hot grey values, inclusive (default the paper's [22, 95]);
    /// mirrored for white-hot images.
    pub grey_band: [u8; 2],
    /// Grey-value polarity of the thermal image; `None` = the rig's (black-hot without one).
    pub polarity: Option<ThermalPolarity>,
    /// Person band in °C (inclusive), used instead of `grey_band` (8-bit images, through the
    /// calibration's grey→°C mapping) or the default [`PersonBand`] (radiometric images)
    /// when set; needs the rig's thermal calibration.
    pub temperature_band: Option<[f64; 2]>,
    /// The automatic band for 8-bit images of unknown gain ([`AutoBand`]), used instead of
    /// `grey_band` and `temperature_band` when set (8-bit images only).
    pub auto_band: Option<AutoBand>,
    /// The default person band of radiometric images (used without `temperature_band`).
    pub person_band: PersonBand,
    /// Bilateral filter range sigma for radiometric images, kelvin (default 1.25: the 20
    /// grey levels of 8-bit images at the synthetic camera's 16 K range).
    pub bilateral_sigma_kelvin: f64,
    /// Erosion kernel size in pixels (square; 1 = none; default 3).
    pub erode: i32,
    /// Dilation kernel size after the erosion (default 3).
    pub dilate: i32,
    /// Smallest component kept, pixels at the frame's resolution (default 60).
    pub min_area: usize,
    /// Dilation of the final person mask, pixels (default 2).
    pub safety_margin: i32,
    /// Depth growing; `None` turns it off.
    pub grow: Option<GrowSettings>,
    /// Warm-object rejection; `None` (default) keeps every component.
    pub shape_check: Option<ShapeCheck>,
    /// How SLAM treats unknown pixels.
    pub unknown_policy: UnknownPolicy,
}

impl Default for MaskSettings {
    fn default() -> Self {
        MaskSettings {
            bilateral_diameter: 5,
            bilateral_sigma_color: 20.0,
            bilateral_sigma_space: 3.0,
            grey_band: [22, 95],
            polarity: None,
            temperature_band: None,
            auto_band: None,
            person_band: PersonBand::default(),
            bilateral_sigma_kelvin: 1.25,
            erode: 3,
            dilate: 3,
            min_area: 60,
            safety_margin: 2,
            grow: Some(GrowSettings::default()),
            shape_check: None,
            unknown_policy: UnknownPolicy::default(),
        }
    }
}

impl MaskSettings {
    fn validate(&self) -> Result<(), MaskError> {
        let bad = |m: &str| Err(MaskError::Settings(m.to_string()));
        if !(0..=15).contains(&self.bilateral_diameter) {
            return bad("bilateral_diameter must be in 0..=15");
        }
        if !(self.bilateral_sigma_color > 0.0 && self.bilateral_sigma_space > 0.0) {
            return bad("bilateral sigmas must be positive");
        }
        if self.grey_band[0] > self.grey_band[1] {
            return bad("grey_band must be [low, high] with low <= high");
        }
        if let Some([a, b]) = self.temperature_band {
            if !(a.is_finite() && b.is_finite() && a < b) {
                return Err(MaskError::Settings(format!(
                    "temperature_band [{a}, {b}] °C: must be [low, high] with low < high"
                )));
            }
        }
        let p = &self.person_band;
        let finite = [p.above_background, p.lowest_low, p.highest_low, p.high]
            .iter()
            .all(|v| v.is_finite());
        if !(finite && p.lowest_low < p.highest_low && p.highest_low < p.high) {
            return bad("person_band: needs lowest_low < highest_low < high (°C)");
        }
        if !(0.0..=0.99).contains(&p.background_smoothing) {
            return bad("person_band.background_smoothing must be in [0, 0.99]");
        }
        if !(self.bilateral_sigma_kelvin.is_finite() && self.bilateral_sigma_kelvin > 0.0) {
            return bad("bilateral_sigma_kelvin must be positive");
        }
        if let Some(a) = &self.auto_band {
            if !(a.separation.is_finite() && a.separation > 0.0 && a.keep <= a.separation) {
                return bad("auto_band: needs 0 < keep <= separation");
            }
        }
        if !(1..=31).contains(&self.erode) || !(1..=31).contains(&self.dilate) {
            return bad("erode and dilate kernel sizes must be in 1..=31");
        }
        if !(0..=30).contains(&self.safety_margin) {
            return bad("safety_margin must be in 0..=30 pixels");
        }
        if let Some(g) = &self.grow {
            let ok = [g.depth_step, g.depth_step_rel, g.radius, g.max_height]
                .iter()
                .all(|v| v.is_finite() && *v >= 0.0);
            if !ok {
                return bad("grow settings must be non-negative");
            }
        }
        Ok(())
    }
}

/// The default person band of radiometric images, in °C: from a margin above the scene's
/// background temperature up to a fixed top.
///
/// People's surfaces are warmer than the room they are in, by an amount that depends on the
/// room: bare skin sits at 32–36 °C, a clothing surface between skin and air (26–32 °C at
/// 20–25 °C, closer to the air the thicker the clothes). A fixed low edge therefore fails
/// either in cool rooms (clothing below it) or in warm ones (walls above it); the low edge
/// follows the background instead. The background is the given percentile of the covered
/// pixels' temperatures (the room fills most of a view; people may fill the rest), followed
/// over frames, and a frame whose percentile jumps up by more than `max_jump` (someone
/// filling the view) keeps the previous value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PersonBand {
    /// Kelvin above the background where the band starts (default 3.0).
    pub above_background: f64,
    /// The low edge never goes below this, °C (default 24).
    pub lowest_low: f64,
    /// The low edge never goes above this, °C (default 31: skin stays in the band whatever
    /// the background estimate says).
    pub highest_low: f64,
    /// The top of the band, °C (default 38: above skin and fever, below hot objects such as
    /// radiators, lamps and hot drinks).
    pub high: f64,
    /// Percentile of the covered temperatures taken as the background (default 0.25).
    pub background_percentile: f64,
    /// Weight of the previous background estimate in each frame's update (default 0.5).
    pub background_smoothing: f64,
    /// Largest upward jump of the background from one frame to the next that is believed,
    /// kelvin (default 2).
    pub max_jump: f64,
}

impl Default for PersonBand {
    fn default() -> Self {
        PersonBand {
            above_background: 3.0,
            lowest_low: 24.0,
            highest_low: 31.0,
            high: 38.0,
            background_percentile: 0.25,
            background_smoothing: 0.5,
            max_jump: 2.0,
        }
    }
}

/// The automatic band of 8-bit images whose grey→temperature mapping is unknown (automatic
/// gain control re-stretches every frame).
///
/// Per frame, on the covered pixels' grey values turned to hotness (black-hot: `255 − g`):
/// Otsu's threshold (OpenCV) splits them into a cold class (the room) and a warm class. People
/// are present when the classes are well apart: `(μ_warm − μ_cold) / (σ_warm + σ_cold) ≥
/// separation` (a room alone, stretched over the 8 bits by the gain, gives about 1–2; a
/// person in front of it 4–8). The band then starts half way between the cold class's 90th
/// and the warm class's 10th percentile (where a pixel half on a person's clothing, half on
/// the room falls) and reaches the hottest grey. Once people were seen, a lower separation
/// (`keep`) suffices in the next frames (hysteresis), so a person partly leaving the view is
/// not dropped at once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AutoBand {
    /// Class separation that says people are present (default 3.0).
    pub separation: f64,
    /// Separation that keeps them present after a frame with people (default 2.5).
    pub keep: f64,
}

impl Default for AutoBand {
    fn default() -> Self {
        AutoBand {
            separation: 3.0,
            keep: 2.5,
        }
    }
}

/// The band a frame was thresholded with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrameBand {
    /// Black-hot grey values `[low, high]` (8-bit images).
    Grey([u8; 2]),
    /// Hotness `[low, 255]` chosen by the automatic band; `None` when it found no people.
    Auto(Option<u8>),
    /// °C `[low, high]` (radiometric images), with the background estimate when the default
    /// person band chose the low edge.
    Celsius {
        /// The band.
        band: [f64; 2],
        /// The background temperature, °C.
        background: Option<f64>,
    },
}

/// One thermal person component and what became of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Component {
    /// Pixels in the thermal band (after the opening).
    pub area: usize,
    /// Pixels after depth growing (before the safety margin).
    pub grown_area: usize,
    /// Extent of the grown region along the camera's y axis, metres.
    pub height_m: f32,
    /// Median depth of the component, metres.
    pub median_depth: f32,
    /// The grown region touches the depth image's border.
    pub touches_border: bool,
    /// Kept as a person (false: rejected by the shape check).
    pub kept: bool,
}

/// The human mask of one frame.
#[derive(Debug, Clone)]
pub struct HumanMask {
    /// [`PERSON`] / [`STATIC`] / [`UNKNOWN`] per depth pixel.
    pub mask: GrayImage,
    /// Share of the depth frame with thermal coverage.
    pub covered_share: f64,
    /// Pixels marked [`PERSON`].
    pub person_pixels: usize,
    /// Components larger than the minimum area, in label order.
    pub components: Vec<Component>,
    /// The policy SLAM should apply to unknown pixels (copied from the settings).
    pub unknown_policy: UnknownPolicy,
    /// The band this frame was thresholded with.
    pub band: FrameBand,
}

impl HumanMask {
    /// True when pixel (x, y) is a person.
    pub fn is_person(&self, x: usize, y: usize) -> bool {
        self.mask.at(x, y) == PERSON
    }

    /// Where SLAM must not take features or map points: 255 on persons, and on unknown pixels
    /// under [`UnknownPolicy::Exclude`]; 0 elsewhere. Under [`UnknownPolicy::GeometricCheck`]
    /// unknown pixels are 0 here and the caller checks their features.
    pub fn exclusion(&self) -> GrayImage {
        let exclude_unknown = self.unknown_policy == UnknownPolicy::Exclude;
        let data = self
            .mask
            .data
            .iter()
            .map(|v| match *v {
                PERSON => 255,
                UNKNOWN if exclude_unknown => 255,
                _ => 0,
            })
            .collect();
        GrayImage {
            width: self.mask.width,
            height: self.mask.height,
            channels: 1,
            data,
        }
    }
}

/// Per-rig tables (depth bearings, band look-up) and scratch: build once, mask every frame.
#[derive(Debug, Clone)]
pub struct Masker {
    settings: MaskSettings,
    width: usize,
    height: usize,
    bearings: Vec<[f32; 2]>,
    in_band: [bool; 256],
    cold: u8,
    polarity: ThermalPolarity,
    /// `(°C per count, °C of count 0)` of a radiometric rig.
    celsius: Option<(f64, f64)>,
    /// The background histogram's bin of every count of a radiometric rig (empty otherwise).
    bin_of_count: Vec<u16>,
    /// Warm readings possibly from something nearer than the depth camera measures.
    near_occluder: Option<NearOccluderTest>,
    /// The automatic band found people in the previous frame.
    auto_present: bool,
    /// The background temperature followed over frames (radiometric default band).
    background: Option<f64>,
    /// Per-frame buffers, reused.
    scratch: Scratch,
}

/// Per-frame buffers of [`Masker`], kept between frames so a frame allocates nothing large.
#[derive(Debug, Clone, Default)]
struct Scratch {
    band: BandScratch,
    /// The opened band over the thermal ROI.
    opened: Vec<u8>,
    /// Component id per depth pixel (full frame: growing leaves the thermal ROI).
    region: Vec<i32>,
    /// Component seeds over the thermal ROI.
    seeds: Vec<u8>,
    /// Every pixel of every region, seeds first (the growing queue), as packed `(x, y)`.
    queue: Vec<u32>,
    /// Person pixels (255) over the frame, before the safety margin.
    person: Vec<u8>,
    /// Depths of each component's thermal pixels.
    depths: Vec<Vec<f32>>,
    /// Quantised temperatures per depth pixel (radiometric frames, inside the thermal ROI).
    levels: Vec<u8>,
    /// The level of every radiometric count for this frame's band.
    level_of: Vec<u8>,
    /// Histogram of covered temperatures (background estimate).
    bins: Vec<u32>,
    hotness: Vec<u8>,
    otsu: Mat,
    labels: Mat,
    near_mat: Mat,
    margin_mat: Mat,
}

/// A borrowed `h x w` single-channel view of `data` (no copy).
fn mat_ref(
    data: &[u8],
    w: usize,
    h: usize,
) -> Result<opencv::boxed_ref::BoxedRef<'_, Mat>, MaskError> {
    Ok(Mat::new_rows_cols_with_data(h as i32, w as i32, data)?)
}

/// The bytes of a single-channel 8-bit `mat` (OpenCV outputs are continuous).
fn bytes(mat: &Mat) -> Result<&[u8], MaskError> {
    if !mat.is_continuous() {
        return Err(MaskError::Settings(
            "internal: non-continuous matrix".into(),
        ));
    }
    Ok(mat.data_bytes()?)
}

/// Erosion (`erode`) or dilation of `src` with a `size` x `size` rectangle into `dst`
/// (a plain copy when `size <= 1`).
fn morph(
    src: &impl opencv::core::ToInputArray,
    dst: &mut Mat,
    size: i32,
    erode: bool,
) -> Result<(), MaskError> {
    if size <= 1 {
        opencv::core::copy_to(src, dst, &opencv::core::no_array())?;
        return Ok(());
    }
    let kernel = imgproc::get_structuring_element(
        imgproc::MORPH_RECT,
        Size::new(size, size),
        Point::new(-1, -1),
    )?;
    let border = imgproc::morphology_default_border_value()?;
    if erode {
        imgproc::erode(
            src,
            dst,
            &kernel,
            Point::new(-1, -1),
            1,
            BORDER_CONSTANT,
            border,
        )?;
    } else {
        imgproc::dilate(
            src,
            dst,
            &kernel,
            Point::new(-1, -1),
            1,
            BORDER_CONSTANT,
            border,
        )?;
    }
    Ok(())
}

impl Masker {
    /// Build the tables for `rig` (its depth camera and thermal calibration).
    pub fn new(rig: &Rig, settings: &MaskSettings) -> Result<Masker, MaskError> {
        settings.validate()?;
        let d = &rig.depth;
        // The growing queue packs pixel coordinates into 16 bits each.
        if d.width > 0xffff || d.height > 0xffff {
            return Err(MaskError::Size {
                image: "depth camera",
                expected: "at most 65535x65535".into(),
                found: format!("{}x{}", d.width, d.height),
            });
        }
        let mut bearings = Vec::with_capacity(d.width * d.height);
        for v in 0..d.height {
            for u in 0..d.width {
                let b = d
                    .normalized(&nalgebra_point(u, v))
                    .map(|n| [n.x as f32, n.y as f32])
                    .unwrap_or([f32::NAN; 2]);
                bearings.push(b);
            }
        }
        let polarity = settings
            .polarity
            .or(rig.thermal.map(|t| t.polarity))
            .unwrap_or(ThermalPolarity::BlackHot);
        let mut in_band = [false; 256];
        match settings.temperature_band {
            Some([lo, hi]) => {
                let t = rig.thermal.ok_or(MaskError::NoTemperatureMapping)?;
                let t = ThermalCamera { polarity, ..t };
                for (g, b) in in_band.iter_mut().enumerate() {
                    let c = t.temperature_of(g as u8);
                    *b = c >= lo && c <= hi;
                }
            }
            None => {
                let [lo, hi] = settings.grey_band;
                for (g, b) in in_band.iter_mut().enumerate() {
                    let bh = match polarity {
                        ThermalPolarity::BlackHot => g as u8,
                        ThermalPolarity::WhiteHot => 255 - g as u8,
                    };
                    *b = bh >= lo && bh <= hi;
                }
            }
        }
        let cold = match polarity {
            ThermalPolarity::BlackHot => 255,
            ThermalPolarity::WhiteHot => 0,
        };
        let celsius = rig.thermal.and_then(|t| t.encoding.celsius_scale());
        let bin_of_count = celsius.map_or_else(Vec::new, |(k, c0)| {
            let (k, c0) = (k as f32, c0 as f32);
            (0..=u16::MAX)
                .map(|count| {
                    let t = c0 + k * f32::from(count);
                    ((t - HIST_LOW) / HIST_BIN).clamp(0.0, (HIST_BINS - 1) as f32) as u16
                })
                .collect()
        });
        Ok(Masker {
            settings: *settings,
            width: d.width,
            height: d.height,
            bearings,
            in_band,
            cold,
            polarity,
            celsius,
            bin_of_count,
            near_occluder: NearOccluderTest::new(rig),
            auto_present: false,
            background: None,
            scratch: Scratch::default(),
        })
    }

    /// The settings in use.
    pub fn settings(&self) -> &MaskSettings {
        &self.settings
    }

    fn check(&self, frame: &RdhFrame) -> Result<(), MaskError> {
        let (w, h) = (self.width, self.height);
        for (image, iw, ih, c, len) in [
            (
                "thermal",
                frame.thermal.width,
                frame.thermal.height,
                frame.thermal.channels,
                frame.thermal.data.len(),
            ),
            (
                "thermal_valid",
                frame.thermal_valid.width,
                frame.thermal_valid.height,
                frame.thermal_valid.channels,
                frame.thermal_valid.data.len(),
            ),
            (
                "depth",
                frame.depth.width,
                frame.depth.height,
                frame.depth.channels,
                frame.depth.data.len(),
            ),
        ] {
            if (iw, ih, c, len) != (w, h, 1, w * h) {
                return Err(MaskError::Size {
                    image,
                    expected: format!("{w}x{h}"),
                    found: format!("{iw}x{ih}x{c}"),
                });
            }
        }
        Ok(())
    }

    /// The human mask of one RDH frame with an 8-bit thermal image.
    pub fn compute(&mut self, frame: &RdhFrame) -> Result<HumanMask, MaskError> {
        if self.celsius.is_some() {
            return Err(MaskError::Encoding(
                "the rig's thermal images are radiometric: mask with compute_radiometric and \
                 the registered counts",
            ));
        }
        self.compute_impl(frame, None)
    }

    /// The human mask of one RDH frame of a radiometric rig: `counts` are the registered
    /// 16-bit counts (`rdh_register::Registrar::register_radiometric_into`), valid where
    /// `frame.thermal_valid` is.
    pub fn compute_radiometric(
        &mut self,
        frame: &RdhFrame,
        counts: &Image<u16>,
    ) -> Result<HumanMask, MaskError> {
        let Some(scale) = self.celsius else {
            return Err(MaskError::Encoding(
                "radiometric counts given, but the rig's thermal images are 8-bit \
                 (thermal_encoding: agc8)",
            ));
        };
        let n = self.width * self.height;
        if (
            counts.width,
            counts.height,
            counts.channels,
            counts.data.len(),
        ) != (self.width, self.height, 1, n)
        {
            return Err(MaskError::Size {
                image: "thermal counts",
                expected: format!("{}x{}", self.width, self.height),
                found: format!("{}x{}x{}", counts.width, counts.height, counts.channels),
            });
        }
        self.compute_impl(frame, Some((counts, scale)))
    }

    /// The band of an 8-bit frame: the automatic one, or the fixed table.
    fn grey_band_of(
        &mut self,
        thermal: &[u8],
        valid: &[u8],
        roi: Rect,
    ) -> Result<FrameBand, MaskError> {
        let Some(auto) = self.settings.auto_band else {
            let [lo, hi] = self.settings.grey_band;
            return Ok(FrameBand::Grey([lo, hi]));
        };
        let w = self.width;
        let sc = &mut self.scratch;
        sc.hotness.clear();
        for y in roi.y..roi.y + roi.h {
            let i = y * w + roi.x;
            for (&g, &c) in thermal[i..i + roi.w].iter().zip(&valid[i..i + roi.w]) {
                if c > 0 {
                    sc.hotness.push(match self.polarity {
                        ThermalPolarity::BlackHot => 255 - g,
                        ThermalPolarity::WhiteHot => g,
                    });
                }
            }
        }
        let need = if self.auto_present {
            auto.keep
        } else {
            auto.separation
        };
        let low = auto_low(&sc.hotness, need, &mut sc.otsu)?;
        self.auto_present = low.is_some();
        let cold_hot: fn(usize) -> usize = match self.polarity {
            ThermalPolarity::BlackHot => |g| 255 - g,
            ThermalPolarity::WhiteHot => |g| g,
        };
        for (g, b) in self.in_band.iter_mut().enumerate() {
            *b = low.is_some_and(|l| cold_hot(g) >= l as usize);
        }
        Ok(FrameBand::Auto(low))
    }

    /// The °C band of a radiometric frame (`counts`, valid where `valid`).
    fn celsius_band_of(&mut self, counts: &[u16], valid: &[u8], roi: Rect) -> FrameBand {
        if let Some(band) = self.settings.temperature_band {
            return FrameBand::Celsius {
                band,
                background: None,
            };
        }
        let p = self.settings.person_band;
        let w = self.width;
        let sc = &mut self.scratch;
        // A histogram rather than a selection: one pass, and its bins are far finer than any
        // camera's noise. Neighbouring pixels alternate between two copies, which are summed
        // after: a room fills a few bins, and one copy would make each increment wait for the
        // previous one to the same bin.
        sc.bins.clear();
        sc.bins.resize(2 * HIST_BINS, 0);
        let (even, odd) = sc.bins.split_at_mut(HIST_BINS);
        let mut total = 0usize;
        // Every second pixel of every second row: the percentile of a room does not need
        // more.
        for y in (roi.y..roi.y + roi.h).step_by(2) {
            let i = y * w + roi.x;
            let cells = counts[i..i + roi.w].iter().zip(&valid[i..i + roi.w]);
            for (j, (&count, &c)) in cells.step_by(2).enumerate() {
                if c > 0 {
                    let b = self.bin_of_count.get(usize::from(count)).copied();
                    let copy = if j % 2 == 0 { &mut *even } else { &mut *odd };
                    if let Some(bin) = copy.get_mut(usize::from(b.unwrap_or(0))) {
                        *bin += 1;
                        total += 1;
                    }
                }
            }
        }
        for (e, o) in even.iter_mut().zip(odd.iter()) {
            *e += o;
        }
        sc.bins.truncate(HIST_BINS);
        let frame_background = percentile(&sc.bins, total, p.background_percentile);
        let background = match (self.background, frame_background) {
            (Some(prev), Some(now)) if now > prev + p.max_jump => Some(prev),
            (Some(prev), Some(now)) => {
                Some(p.background_smoothing * prev + (1.0 - p.background_smoothing) * now)
            }
            (prev, now) => now.or(prev),
        };
        self.background = background;
        let low = background
            .map_or(p.lowest_low, |b| b + p.above_background)
            .clamp(p.lowest_low, p.highest_low);
        FrameBand::Celsius {
            band: [low, p.high],
            background,
        }
    }

    fn compute_impl(
        &mut self,
        frame: &RdhFrame,
        counts: Option<(&Image<u16>, (f64, f64))>,
    ) -> Result<HumanMask, MaskError> {
        self.check(frame)?;
        let s = self.settings;
        let (w, h) = (self.width, self.height);
        let n = w * h;
        let valid = &frame.thermal_valid.data[..n];
        let (covered_count, covered_box) = Rect::of_nonzero(valid, w);
        let mut out = GrayImage::new(w, h, 1);
        // Unknown where thermal says nothing, static where it does; persons are added below.
        for (o, &c) in out.data.iter_mut().zip(valid) {
            *o = if c > 0 { STATIC } else { UNKNOWN };
        }
        let mut components = Vec::new();
        let mut person_pixels = 0;
        let mut frame_band = match counts {
            Some(_) => FrameBand::Celsius {
                band: s
                    .temperature_band
                    .unwrap_or([s.person_band.lowest_low, s.person_band.high]),
                background: None,
            },
            None if s.auto_band.is_some() => FrameBand::Auto(None),
            None => FrameBand::Grey(s.grey_band),
        };
        if let Some(covered_box) = covered_box {
            let roi = covered_box.around_covered(&s, w, h);
            // 2–4. Bilateral filter, band and opening, on the ROI only.
            match counts {
                Some((counts, (k, c0))) => {
                    let scale = [k as f32, c0 as f32];
                    frame_band = self.celsius_band_of(&counts.data, valid, roi);
                    let FrameBand::Celsius { band, .. } = frame_band else {
                        return Err(MaskError::Settings("internal: band kind".into()));
                    };
                    let q = Quantiser::new(band);
                    let sc = &mut self.scratch;
                    // A table over every count: one conversion per count between levels 1
                    // and 255 (the others clamp to them) instead of one per pixel, since
                    // rounding does not vectorise, and a lookup with no clamp or bounds check.
                    let count_of = |t: f32| ((t - scale[1]) / scale[0]).clamp(0.0, 65535.0);
                    let c_lo = count_of(q.base - q.step) as usize;
                    let c_hi = (count_of(q.base + 255.0 * q.step).ceil() as usize).max(c_lo);
                    let level = |c: usize| q.level(scale[1] + scale[0] * c as f32);
                    sc.level_of.resize(1 << 16, 0);
                    let Ok(table) = <&mut [u8; 1 << 16]>::try_from(&mut sc.level_of[..]) else {
                        return Err(MaskError::Settings("internal: level table".into()));
                    };
                    table[..c_lo].fill(level(c_lo));
                    for (c, l) in table.iter_mut().enumerate().take(c_hi + 1).skip(c_lo) {
                        *l = level(c);
                    }
                    table[c_hi + 1..].fill(level(c_hi));
                    sc.levels.resize(n, 0);
                    for y in roi.y..roi.y + roi.h {
                        let i = y * w + roi.x;
                        let cells = sc.levels[i..i + roi.w]
                            .iter_mut()
                            .zip(&counts.data[i..i + roi.w]);
                        for (g, &c) in cells {
                            *g = table[usize::from(c)];
                        }
                    }
                    let mut in_band = [false; 256];
                    let (a, b) = (q.level(band[0] as f32), q.level(band[1] as f32));
                    for (g, v) in in_band.iter_mut().enumerate() {
                        *v = (a as usize..=b as usize).contains(&g);
                    }
                    let s16 = MaskSettings {
                        bilateral_sigma_color: s.bilateral_sigma_kelvin / q.step as f64,
                        ..s
                    };
                    band::opened_band(
                        &sc.levels,
                        valid,
                        w,
                        roi,
                        &s16,
                        &in_band,
                        0,
                        &mut sc.band,
                        &mut sc.opened,
                    )?;
                }
                None => {
                    frame_band = self.grey_band_of(&frame.thermal.data, valid, roi)?;
                    let sc = &mut self.scratch;
                    band::opened_band(
                        &frame.thermal.data,
                        valid,
                        w,
                        roi,
                        &s,
                        &self.in_band,
                        self.cold,
                        &mut sc.band,
                        &mut sc.opened,
                    )?;
                }
            }
            let sc = &mut self.scratch;
            if let Some(test) = &self.near_occluder {
                test.hide(
                    &mut sc.opened,
                    roi,
                    &frame.depth.data[..n],
                    &self.bearings[..n],
                    &mut out.data,
                );
            }
            let grown = grow::components(
                &GrowInput {
                    width: w,
                    height: h,
                    depth: &frame.depth.data[..n],
                    bearings: &self.bearings[..n],
                    valid,
                    roi,
                },
                &s,
                sc,
            )?;
            components = grown.components;
            if let Some(person_box) = grown.person_box {
                person_pixels = mark_persons(&mut out.data, w, h, person_box, &s, sc)?;
            }
        }
        Ok(HumanMask {
            mask: out,
            covered_share: covered_count as f64 / n.max(1) as f64,
            person_pixels,
            components,
            unknown_policy: s.unknown_policy,
            band: frame_band,
        })
    }
}

/// Temperatures as 8-bit levels for the filter and the band: the band and a margin around it
/// spread over levels 1–255 (0 is left for uncovered pixels, colder than everything).
///
/// OpenCV's bilateral filter has a fixed range table for 8-bit images; for floats it builds
/// one per call (4096 exponentials) and reads past it at the borders of sub-matrices, so the
/// filter runs on levels. A level is `(high − low + 3.5 K) / 254`, 0.065 K for the default
/// band at 22 °C: finer than the noise of radiometric cameras (FLIR T1040: < 0.02 K NETD at
/// 30 °C, but 0.05–0.1 K for most). Values more than 2.5 K below the band or 1 K above it
/// are clamped, which the filter's range kernel (σ 1.25 K) weighs at most 13 % as much as a
/// neighbour at the band edge.
#[derive(Debug, Clone, Copy)]
struct Quantiser {
    /// °C of level 1.
    base: f32,
    /// Kelvin per level.
    step: f32,
}

impl Quantiser {
    fn new([lo, hi]: [f64; 2]) -> Quantiser {
        let base = lo - 2.5;
        Quantiser {
            base: base as f32,
            step: ((hi + 1.0 - base) / 254.0) as f32,
        }
    }

    fn level(&self, celsius: f32) -> u8 {
        (1.0 + ((celsius - self.base) / self.step).round()).clamp(1.0, 255.0) as u8
    }
}

/// Lowest temperature of the background histogram, °C.
const HIST_LOW: f32 = -40.0;
/// Bin width of the background histogram, kelvin.
const HIST_BIN: f32 = 0.05;
/// Bins of the background histogram (−40 to 160 °C).
const HIST_BINS: usize = 4000;

/// The `q` quantile (0..1) of the histogram `bins` of `total` values (bin centre, °C), `None`
/// when empty.
fn percentile(bins: &[u32], total: usize, q: f64) -> Option<f64> {
    if total == 0 {
        return None;
    }
    let target = ((q.clamp(0.0, 1.0) * total as f64).ceil() as usize).max(1);
    let mut acc = 0usize;
    for (k, &c) in bins.iter().enumerate() {
        acc += c as usize;
        if acc >= target {
            return Some((HIST_LOW + (k as f32 + 0.5) * HIST_BIN) as f64);
        }
    }
    None
}

/// The automatic band's low edge in hotness for the covered pixels' `hotness`, or `None`
/// when the two classes are less than `need` apart (see [`AutoBand`]).
fn auto_low(hotness: &[u8], need: f64, otsu: &mut Mat) -> Result<Option<u8>, MaskError> {
    if hotness.len() < 16 {
        return Ok(None);
    }
    let src = mat_ref(hotness, hotness.len(), 1)?;
    let t = imgproc::threshold(
        &src,
        otsu,
        0.0,
        255.0,
        imgproc::THRESH_BINARY | imgproc::THRESH_OTSU,
    )?;
    let mut hist = [0usize; 256];
    for &v in hotness {
        hist[v as usize] += 1;
    }
    let t = t.clamp(0.0, 254.0) as usize;
    let stats = |r: std::ops::RangeInclusive<usize>| {
        let n: usize = hist[r.clone()].iter().sum();
        if n == 0 {
            return None;
        }
        let mean = r.clone().map(|g| g as f64 * hist[g] as f64).sum::<f64>() / n as f64;
        let var = r
            .clone()
            .map(|g| (g as f64 - mean).powi(2) * hist[g] as f64)
            .sum::<f64>()
            / n as f64;
        let quantile = |q: f64| {
            let target = (q * n as f64).ceil().max(1.0) as usize;
            let mut acc = 0;
            for g in r.clone() {
                acc += hist[g];
                if acc >= target {
                    return g as f64;
                }
            }
            *r.end() as f64
        };
        Some((mean, var.sqrt(), quantile(0.1), quantile(0.9)))
    };
    let (Some((m0, s0, _, cold90)), Some((m1, s1, warm10, _))) = (stats(0..=t), stats(t + 1..=255))
    else {
        return Ok(None);
    };
    let separation = (m1 - m0) / (s0 + s1).max(1.0);
    if separation < need {
        return Ok(None);
    }
    Ok(Some(
        (0.5 * (cold90 + warm10)).round().clamp(1.0, 255.0) as u8
    ))
}

/// Step 8: the person pixels of `sc.person` (frame-sized, all inside `person_box`) dilated
/// by the safety margin into `mask`; returns the number of person pixels.
fn mark_persons(
    mask: &mut [u8],
    w: usize,
    h: usize,
    person_box: Rect,
    s: &MaskSettings,
    sc: &mut Scratch,
) -> Result<usize, MaskError> {
    let m = s.safety_margin.max(0) as usize;
    // The dilation reads only person pixels, all inside the box: grown by the margin, the
    // box holds every pixel the dilation can reach.
    let r = person_box.padded(m, w, h);
    let person = mat_ref(&sc.person, w, h)?;
    let part = person.roi(r.cv())?;
    morph(&part, &mut sc.margin_mat, 2 * s.safety_margin + 1, false)?;
    let mut count = 0;
    for (y, row) in (r.y..).zip(bytes(&sc.margin_mat)?.chunks_exact(r.w)) {
        let i = y * w + r.x;
        for (o, &p) in mask[i..i + r.w].iter_mut().zip(row) {
            if p > 0 {
                *o = PERSON;
                count += 1;
            }
        }
    }
    Ok(count)
}

fn nalgebra_point(u: usize, v: usize) -> nalgebra::Point2<f64> {
    nalgebra::Point2::new(u as f64, v as f64)
}

/// The human mask of one frame (builds the rig's tables each call; use [`Masker`] for
/// sequences).
pub fn human_mask(
    frame: &RdhFrame,
    rig: &Rig,
    settings: &MaskSettings,
) -> Result<HumanMask, MaskError> {
    Masker::new(rig, settings)?.compute(frame)
}

/// An overlay for people to look at: the registered colour (grey where invalid), persons
/// tinted red, unknown pixels darkened and tinted blue.
pub fn overlay(frame: &RdhFrame, mask: &HumanMask) -> RgbImage {
    let (w, h) = (mask.mask.width, mask.mask.height);
    let mut out = RgbImage::new(w, h, 3);
    for i in 0..w * h {
        let base: [f32; 3] = if frame.rgb_valid.data.get(i).copied().unwrap_or(0) > 0 {
            let p = &frame.rgb.data[3 * i..3 * i + 3];
            [p[0] as f32, p[1] as f32, p[2] as f32]
        } else {
            [96.0; 3]
        };
        let c = match mask.mask.data[i] {
            PERSON => [0.5 * base[0] + 127.0, 0.5 * base[1], 0.5 * base[2]],
            UNKNOWN => [0.5 * base[0], 0.5 * base[1], 0.5 * base[2] + 60.0],
            _ => base,
        };
        for (o, v) in out.data[3 * i..3 * i + 3].iter_mut().zip(c) {
            *o = v.clamp(0.0, 255.0) as u8;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn percentile_of_a_histogram() {
        let mut bins = vec![0u32; HIST_BINS];
        // 30 values at 22.0 °C, 10 at 33.0 °C.
        bins[((22.0 - HIST_LOW) / HIST_BIN) as usize] = 30;
        bins[((33.0 - HIST_LOW) / HIST_BIN) as usize] = 10;
        let p25 = percentile(&bins, 40, 0.25).unwrap();
        assert!((p25 - 22.0).abs() <= 0.05, "{p25}");
        let p90 = percentile(&bins, 40, 0.9).unwrap();
        assert!((p90 - 33.0).abs() <= 0.05, "{p90}");
        assert_eq!(percentile(&bins, 0, 0.5), None);
    }

    /// Hotness values: a room spread over `room`, people over `people` (uniform), `n` each.
    fn scene(room: [u8; 2], people: Option<[u8; 2]>, n: usize) -> Vec<u8> {
        let spread =
            |[a, b]: [u8; 2], k: usize| a + ((k * 7919) % (b as usize - a as usize + 1)) as u8;
        let mut v: Vec<u8> = (0..3 * n).map(|k| spread(room, k)).collect();
        if let Some(p) = people {
            v.extend((0..n).map(|k| spread(p, k)));
        }
        v
    }

    #[test]
    fn automatic_band_separates_people_from_a_stretched_room() {
        let mut otsu = Mat::default();
        // AGC with people: room in the bottom fifth, people in the top half.
        let with = scene([0, 50], Some([170, 255]), 2000);
        let low = auto_low(&with, 3.0, &mut otsu).unwrap().unwrap();
        assert!((80..=140).contains(&low), "{low}");
        // The room alone, stretched over the 8 bits: no people.
        let alone = scene([0, 255], None, 2000);
        assert_eq!(auto_low(&alone, 3.0, &mut otsu).unwrap(), None);
        assert_eq!(auto_low(&[], 3.0, &mut otsu).unwrap(), None);
    }

    #[test]
    fn bands_with_low_not_below_high_are_errors() {
        let s = MaskSettings {
            temperature_band: Some([30.0, 30.0]),
            ..MaskSettings::default()
        };
        let e = Masker::new(&Rig::paper(), &s).unwrap_err().to_string();
        assert!(
            e.contains("temperature_band [30, 30]") && e.contains("low < high"),
            "{e}"
        );
        let s = MaskSettings {
            person_band: PersonBand {
                high: 20.0,
                ..PersonBand::default()
            },
            ..MaskSettings::default()
        };
        let e = Masker::new(&Rig::paper(), &s).unwrap_err().to_string();
        assert!(e.contains("person_band"), "{e}");
    }
}
