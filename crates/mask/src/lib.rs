//! rdhslam human masks: where the people are in an RDH frame, from its registered thermal
//! image (paper §2.1; DESIGN §1.3).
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
//!    temperature band in °C through the calibration's grey→°C mapping.
//! 4. **Erode then dilate** (opening; OpenCV, rectangular kernels), restricted to covered pixels.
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

use band::{BandScratch, Rect};
use grow::GrowInput;
use opencv::core::{Mat, Point, Size, BORDER_CONSTANT};
use opencv::imgproc;
use opencv::prelude::*;
use rdh_core::image::{GrayImage, RgbImage};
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
    /// Person band in °C (inclusive), used instead of `grey_band` when set; needs the rig's
    /// thermal calibration.
    pub temperature_band: Option<[f64; 2]>,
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
            if !(a.is_finite() && b.is_finite() && a <= b) {
                return bad("temperature_band must be [low, high] °C");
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
        Ok(Masker {
            settings: *settings,
            width: d.width,
            height: d.height,
            bearings,
            in_band,
            cold,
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

    /// The human mask of one RDH frame.
    pub fn compute(&mut self, frame: &RdhFrame) -> Result<HumanMask, MaskError> {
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
        if let Some(covered_box) = covered_box {
            let roi = covered_box.around_covered(&s, w, h);
            let sc = &mut self.scratch;
            // 2–4. Bilateral filter, band and opening, on the ROI only.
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
        })
    }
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
