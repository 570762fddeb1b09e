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
//! Assumptions: the camera is roughly upright (the camera's y axis is used as the vertical
//! for the growing cylinder and the height check); people are warmer than the background,
//! and only warm objects in the band can be confused with them.

use opencv::core::{Mat, Point, Size, BORDER_CONSTANT, CV_32S};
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
    covered: Vec<bool>,
    grey: Vec<u8>,
    band: Vec<u8>,
    opened: Vec<u8>,
    region: Vec<i32>,
    seeds: Vec<u8>,
    queue: Vec<u32>,
    person: Vec<u8>,
    filtered_mat: Mat,
    eroded_mat: Mat,
    opened_mat: Mat,
    labels: Mat,
    stats: Mat,
    centroids: Mat,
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
        let sc = &mut self.scratch;
        let depth = &frame.depth.data[..n];
        let bearings = &self.bearings[..n];
        sc.covered.clear();
        sc.covered
            .extend(frame.thermal_valid.data.iter().map(|v| *v > 0));
        let covered = &sc.covered[..n];
        let covered_count = covered.iter().filter(|c| **c).count();
        let mut out = GrayImage::new(w, h, 1);
        let mut components = Vec::new();
        sc.person.clear();
        sc.person.resize(n, 0);
        let mut any_person = false;
        if covered_count > 0 {
            // 2. Bilateral filter with uncovered pixels at the cold end.
            let cold = self.cold;
            sc.grey.clear();
            sc.grey.extend(
                frame
                    .thermal
                    .data
                    .iter()
                    .zip(covered)
                    .map(|(g, c)| if *c { *g } else { cold }),
            );
            let filtered: &[u8] = if s.bilateral_diameter > 0 {
                imgproc::bilateral_filter(
                    &mat_ref(&sc.grey, w, h)?,
                    &mut sc.filtered_mat,
                    s.bilateral_diameter,
                    s.bilateral_sigma_color,
                    s.bilateral_sigma_space,
                    opencv::core::BORDER_REPLICATE,
                )?;
                bytes(&sc.filtered_mat)?
            } else {
                &sc.grey
            };
            // 3. Threshold.
            let in_band = &self.in_band;
            sc.band.clear();
            sc.band.extend(filtered.iter().zip(covered).map(|(g, c)| {
                if *c && in_band[*g as usize] {
                    255
                } else {
                    0
                }
            }));
            // 4. Opening, restricted to covered pixels.
            morph(&mat_ref(&sc.band, w, h)?, &mut sc.eroded_mat, s.erode, true)?;
            morph(&sc.eroded_mat, &mut sc.opened_mat, s.dilate, false)?;
            sc.opened.clear();
            sc.opened
                .extend(
                    bytes(&sc.opened_mat)?
                        .iter()
                        .zip(covered)
                        .map(|(o, c)| if *c { *o } else { 0 }),
                );
            // 5. Components.
            let count = imgproc::connected_components_with_stats(
                &mat_ref(&sc.opened, w, h)?,
                &mut sc.labels,
                &mut sc.stats,
                &mut sc.centroids,
                8,
                CV_32S,
            )?;
            if !sc.labels.is_continuous() {
                return Err(MaskError::Settings(
                    "internal: non-continuous labels".into(),
                ));
            }
            let labels: &[i32] = sc.labels.data_typed::<i32>()?;
            // Map OpenCV labels to kept component ids (>= 1), or 0.
            let mut id_of = vec![0i32; count.max(1) as usize];
            let mut areas = Vec::new();
            for l in 1..count {
                let area = *sc.stats.at_2d::<i32>(l, imgproc::CC_STAT_AREA)? as usize;
                if area >= s.min_area {
                    areas.push(area);
                    id_of[l as usize] = areas.len() as i32;
                }
            }
            let k = areas.len();
            sc.region.clear();
            sc.region.extend(
                labels
                    .iter()
                    .map(|l| id_of.get(*l as usize).copied().unwrap_or(0)),
            );
            let region = &mut sc.region[..n];
            // Component 3D statistics from their thermal pixels.
            let mut depths: Vec<Vec<f32>> = vec![Vec::new(); k + 1];
            if k > 0 {
                for (r, &z) in region.iter().zip(depth) {
                    if *r > 0 && z > 0.0 {
                        depths[*r as usize].push(z);
                    }
                }
            }
            let median: Vec<f32> = depths
                .iter_mut()
                .map(|d| {
                    if d.is_empty() {
                        0.0
                    } else {
                        let m = d.len() / 2;
                        *d.select_nth_unstable_by(m, |a, b| a.total_cmp(b)).1
                    }
                })
                .collect();
            // Centroid (x, z) and y range of pixels near the median depth.
            let mut sx = vec![0f64; k + 1];
            let mut sz = vec![0f64; k + 1];
            let mut cnt = vec![0usize; k + 1];
            let mut ymin = vec![f32::INFINITY; k + 1];
            let mut ymax = vec![f32::NEG_INFINITY; k + 1];
            if k > 0 {
                for ((r, &z), b) in region.iter().zip(depth).zip(bearings) {
                    let r = *r as usize;
                    if r > 0 && z > 0.0 && !b[0].is_nan() && (z - median[r]).abs() < 0.4 {
                        sx[r] += (b[0] * z) as f64;
                        sz[r] += z as f64;
                        cnt[r] += 1;
                        let y = b[1] * z;
                        ymin[r] = ymin[r].min(y);
                        ymax[r] = ymax[r].max(y);
                    }
                }
            }
            let cx: Vec<f32> = (0..=k)
                .map(|r| (sx[r] / cnt[r].max(1) as f64) as f32)
                .collect();
            let cz: Vec<f32> = (0..=k)
                .map(|r| (sz[r] / cnt[r].max(1) as f64) as f32)
                .collect();
            // 6. Depth growing.
            if let (Some(g), true) = (s.grow, k > 0) {
                sc.seeds.clear();
                sc.seeds
                    .extend(region.iter().map(|r| if *r > 0 { 255 } else { 0 }));
                morph(&mat_ref(&sc.seeds, w, h)?, &mut sc.near_mat, 5, false)?;
                let near = &bytes(&sc.near_mat)?[..n];
                let queue = &mut sc.queue;
                queue.clear();
                queue.extend(
                    region
                        .iter()
                        .enumerate()
                        .filter(|(_, r)| **r > 0)
                        .map(|(i, _)| i as u32),
                );
                let (mut gymin, mut gymax) = (ymin.clone(), ymax.clone());
                let r2 = g.radius * g.radius;
                let mut head = 0;
                while head < queue.len() {
                    let i = queue[head] as usize;
                    head += 1;
                    let r = region[i] as usize;
                    let zp = depth[i];
                    if zp <= 0.0 || cnt[r] == 0 {
                        continue;
                    }
                    let (x, y) = (i % w, i / w);
                    let step = g.depth_step + g.depth_step_rel * zp;
                    let (ccx, ccz) = (cx[r], cz[r]);
                    let mut visit = |j: usize| {
                        if region[j] != 0 || (covered[j] && near[j] == 0) {
                            return;
                        }
                        let z = depth[j];
                        let b = bearings[j];
                        if z <= 0.0 || b[0].is_nan() || (z - zp).abs() > step {
                            return;
                        }
                        let (px, py) = (b[0] * z, b[1] * z);
                        let (dx, dz) = (px - ccx, z - ccz);
                        if dx * dx + dz * dz > r2 {
                            return;
                        }
                        let lo = gymin[r].min(py);
                        let hi = gymax[r].max(py);
                        if hi - lo > g.max_height {
                            return;
                        }
                        gymin[r] = lo;
                        gymax[r] = hi;
                        region[j] = r as i32;
                        queue.push(j as u32);
                    };
                    if x > 0 {
                        visit(i - 1);
                    }
                    if x + 1 < w {
                        visit(i + 1);
                    }
                    if y > 0 {
                        visit(i - w);
                    }
                    if y + 1 < h {
                        visit(i + w);
                    }
                }
            }
            // 7. Shape statistics and check.
            let mut grown = vec![0usize; k + 1];
            let mut border = vec![false; k + 1];
            let mut hy0 = vec![f32::INFINITY; k + 1];
            let mut hy1 = vec![f32::NEG_INFINITY; k + 1];
            if k > 0 {
                for (y, ((rrow, zrow), brow)) in region
                    .chunks_exact(w)
                    .zip(depth.chunks_exact(w))
                    .zip(bearings.chunks_exact(w))
                    .enumerate()
                {
                    let edge_row = y == 0 || y + 1 == h;
                    for (x, ((r, &z), b)) in rrow.iter().zip(zrow).zip(brow).enumerate() {
                        let r = *r as usize;
                        if r == 0 {
                            continue;
                        }
                        grown[r] += 1;
                        if edge_row || x == 0 || x + 1 == w {
                            border[r] = true;
                        }
                        if z > 0.0 && !b[0].is_nan() {
                            hy0[r] = hy0[r].min(b[1] * z);
                            hy1[r] = hy1[r].max(b[1] * z);
                        }
                    }
                }
            }
            let mut kept = vec![true; k + 1];
            for r in 1..=k {
                let height = if hy1[r] >= hy0[r] {
                    hy1[r] - hy0[r]
                } else {
                    0.0
                };
                if let Some(c) = s.shape_check {
                    kept[r] = height >= c.min_height || border[r];
                }
                components.push(Component {
                    area: areas[r - 1],
                    grown_area: grown[r],
                    height_m: height,
                    median_depth: median[r],
                    touches_border: border[r],
                    kept: kept[r],
                });
            }
            if k > 0 {
                for (p, r) in sc.person.iter_mut().zip(region.iter()) {
                    if *r > 0 && kept[*r as usize] {
                        *p = 255;
                        any_person = true;
                    }
                }
            }
        }
        // 8. Safety margin.
        let person: &[u8] = if s.safety_margin > 0 && any_person {
            morph(
                &mat_ref(&sc.person, w, h)?,
                &mut sc.margin_mat,
                2 * s.safety_margin + 1,
                false,
            )?;
            bytes(&sc.margin_mat)?
        } else {
            &sc.person
        };
        let mut person_pixels = 0;
        for ((o, &p), &c) in out.data.iter_mut().zip(person).zip(covered) {
            *o = if p > 0 {
                person_pixels += 1;
                PERSON
            } else if c {
                STATIC
            } else {
                UNKNOWN
            };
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
