//! rdhslam registration: the RGB and thermal images resampled into the depth camera's frame,
//! giving an RDH frame (paper §1.4, eq. 11–13).
//!
//! # Model
//!
//! For every depth pixel `u_d = (u, v)` with a measured depth `z_d` (metres, the file value
//! divided by the rig's `depth_factor`):
//!
//! 1. **Undistort and lift**: `P_d = z_d (x, y, 1)` where `(x, y)` are the undistorted
//!    normalised coordinates of `u_d` through the depth camera's Brown–Conrady model
//!    ([`rdh_core::PinholeCamera::normalized`]). These bearings depend only on the rig, so
//!    [`Registrar`] computes them once; a frame then costs one multiply per pixel to lift.
//! 2. **Move**: `P_x = R_d→x P_d + t_d→x` for the colour (`x = rgb`) and thermal (`x = t`)
//!    cameras, with the rig's extrinsics.
//! 3. **Project** through the target camera's intrinsics and distortion. Points behind the
//!    camera, outside its image (pixel centres `0..w-1` with half a pixel of margin), or beyond
//!    the radius where the target's radial distortion stops being monotonic (where the model
//!    folds back and would give a wrong pixel) are not seen.
//! 4. **Occlusion** (z-buffer): a forward pass splats every projected point's target depth
//!    `z_x` into a coarse grid over the target image whose cells are
//!    [`RegisterOptions::zbuffer_cell`] depth-pixel footprints wide (a depth pixel covers about
//!    `f_x / f_d` target pixels, so a grid at target resolution would be full of holes); each
//!    cell keeps the nearest depth. A point is occluded when its `z_x` exceeds its cell's
//!    nearest depth by more than `occlusion_tolerance + occlusion_tolerance_rel · z_x`.
//!    A far surface hidden behind a near one in the target camera therefore does not take the
//!    near one's colour. Near an occluding edge the test errs towards invalid (up to about one
//!    cell), never towards a wrong colour.
//! 5. **Sample**: colour bilinearly, thermal bilinearly or by nearest neighbour
//!    ([`Sampling`]), clamping the 2x2 neighbourhood at the image border. A 16-bit
//!    radiometric thermal image is sampled the same way into 16-bit counts
//!    ([`Registrar::register_radiometric_into`]); the RDH frame's 8-bit thermal image then
//!    shows those temperatures through the calibration's display window and polarity.
//!
//! Depth holes at most [`RegisterOptions::hole_fill`] pixels wide are the exception to "no
//! depth, no colour": they are projected at the farther of the depths bounding them (the
//! background beside a depth edge, which the depth camera's edge shadow hides; see `holes`)
//! and, when that guessed point is seen and not occluded, take its colour and thermal value.
//! Their depth stays 0: the tracker uses them as features without depth.
//!
//! Every output pixel is written on every frame: a pixel without depth (beyond those narrow
//! holes), without a valid bearing, outside a camera's view or occluded holds 0 and validity
//! 0 (never a stale value). A rig without a thermal camera gives an all-zero thermal image and
//! validity. When the colour camera *is* the depth camera (identity extrinsics, same
//! intrinsics, distortion and size, as in 7-Scenes' registered data), colour is copied pixel
//! for pixel with no resampling and no occlusion test, and is valid also where depth is
//! missing: that colour needs no depth to be placed.
//!
//! Assumptions: the three images are taken at the same instant (moving people are where the
//! depth camera saw them); depth is the distance along the depth camera's optical axis.
//!
//! # Implementation
//!
//! Built for ~3 ms per 512x424 frame on one core: per-rig tables of rotated rays and, for a
//! target that sees only part of the depth frame, of the depths at which each depth pixel can
//! land in it (`reach`); per frame two vectorised passes over depth rows (project and splat,
//! then re-project the seen span, test occlusion and sample in fixed point; `target`,
//! `sample`), compiled for SSE2, AVX2 and AVX-512 with identical results (`simd`).

use nalgebra::Point2;
use rdh_core::image::{DepthImage, GrayImage, Image, RgbImage};
use rdh_core::{PinholeCamera, RawFrame, RdhFrame, Rig, ThermalImage};

mod holes;
mod reach;
mod sample;
mod simd;
mod target;

use target::Target;

/// Everything that can go wrong while registering a frame.
#[derive(Debug, thiserror::Error)]
pub enum RegisterError {
    /// An image whose size or channel count does not match its camera.
    #[error(
        "frame {index}: the {image} image is {found}, the rig's {image} camera needs {expected}"
    )]
    ImageSize {
        /// Frame index.
        index: usize,
        /// Which image: `depth`, `rgb` or `thermal`.
        image: &'static str,
        /// What the rig needs, `WxHxC`.
        expected: String,
        /// What the frame has, `WxHxC`.
        found: String,
    },
    /// The rig has a thermal camera but the frame has no thermal image.
    #[error("frame {index}: the rig has a thermal camera but the frame has no thermal image")]
    MissingThermal {
        /// Frame index.
        index: usize,
    },
    /// The frame has a thermal image but the rig has no thermal camera to register it with.
    #[error("frame {index}: the frame has a thermal image but the rig has no thermal camera")]
    UnexpectedThermal {
        /// Frame index.
        index: usize,
    },
    /// A thermal image whose bit depth is not the rig's thermal encoding.
    #[error("frame {index}: {message}")]
    ThermalEncoding {
        /// Frame index.
        index: usize,
        /// What does not match.
        message: &'static str,
    },
    /// A rig that cannot be used (zero size, non-positive focal length, non-finite values).
    #[error("invalid rig: {0}")]
    InvalidRig(String),
    /// Options out of range.
    #[error("invalid registration options: {0}")]
    InvalidOptions(String),
}

/// How a target image is sampled at a non-integer pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sampling {
    /// Bilinear interpolation of the 2x2 neighbourhood.
    #[default]
    Bilinear,
    /// The nearest pixel (keeps the original grey values, e.g. for exact thresholds).
    Nearest,
}

/// Registration options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegisterOptions {
    /// Colour sampling (default bilinear).
    pub rgb_sampling: Sampling,
    /// Thermal sampling (default bilinear).
    pub thermal_sampling: Sampling,
    /// Resolve occlusion with the z-buffer (default true).
    pub occlusion: bool,
    /// Absolute z-buffer tolerance, metres (default 0.03).
    pub occlusion_tolerance: f32,
    /// Depth-proportional z-buffer tolerance, metres per metre (default 0.02).
    pub occlusion_tolerance_rel: f32,
    /// Z-buffer cell width in depth-pixel footprints on the target image (default 1.5; at
    /// least 1). Smaller cells leave holes in near surfaces through which far points pass;
    /// larger cells invalidate more far pixels next to occluding edges.
    pub zbuffer_cell: f32,
    /// Depths beyond this many metres are treated as no measurement (default 20; 7-Scenes
    /// stores 65535 for missing depth).
    pub max_depth: f32,
    /// Depth holes at most this many depth pixels wide (along a row, else a column) take the
    /// colour and thermal values seen at the farther of the depths bounding them, i.e. the
    /// background beside a depth edge; their depth stays 0. 0 (the default) leaves every
    /// hole blank: on synthetic sequences with edge-shadow holes, filling them doubled the
    /// keyframes and cost accuracy (features on occlusion boundaries are not fixed points).
    /// Same-camera colour needs no depth and is kept in every hole.
    pub hole_fill: usize,
}

impl Default for RegisterOptions {
    fn default() -> Self {
        RegisterOptions {
            rgb_sampling: Sampling::Bilinear,
            thermal_sampling: Sampling::Bilinear,
            occlusion: true,
            occlusion_tolerance: 0.03,
            occlusion_tolerance_rel: 0.02,
            zbuffer_cell: 1.5,
            max_depth: 20.0,
            hole_fill: 0,
        }
    }
}

impl RegisterOptions {
    fn validate(&self) -> Result<(), RegisterError> {
        let bad = |m: &str| Err(RegisterError::InvalidOptions(m.to_string()));
        if !(self.occlusion_tolerance.is_finite() && self.occlusion_tolerance >= 0.0) {
            return bad("occlusion_tolerance must be a non-negative number of metres");
        }
        if !(self.occlusion_tolerance_rel.is_finite() && self.occlusion_tolerance_rel >= 0.0) {
            return bad("occlusion_tolerance_rel must be non-negative");
        }
        if !(self.zbuffer_cell.is_finite() && (1.0..=16.0).contains(&self.zbuffer_cell)) {
            return bad("zbuffer_cell must be in [1, 16]");
        }
        if self.max_depth.is_nan() || self.max_depth <= 0.0 {
            return bad("max_depth must be positive");
        }
        if self.hole_fill > 1000 {
            return bad("hole_fill must be at most 1000 pixels");
        }
        Ok(())
    }
}

fn check_camera(name: &str, cam: &PinholeCamera) -> Result<(), RegisterError> {
    let finite = [cam.fx, cam.fy, cam.cx, cam.cy]
        .iter()
        .chain(cam.distortion.to_array().iter())
        .all(|v| v.is_finite());
    if cam.width == 0 || cam.height == 0 || !finite || cam.fx <= 0.0 || cam.fy <= 0.0 {
        return Err(RegisterError::InvalidRig(format!(
            "the {name} camera needs a positive size, positive focal lengths and finite values"
        )));
    }
    Ok(())
}

/// Per-rig registration tables and scratch buffers: build once, register every frame.
#[derive(Debug, Clone)]
pub struct Registrar {
    rig: Rig,
    options: RegisterOptions,
    /// Undistorted normalised (x, y) of every depth pixel, row-major; NaN where the depth
    /// camera's distortion could not be inverted.
    bearings: Vec<[f32; 2]>,
    rgb: Target,
    thermal: Option<Target>,
    /// 8-bit display grey of every radiometric count (radiometric rigs only).
    display: Vec<u8>,
    /// Registered counts when the caller does not keep them.
    counts: Image<u16>,
    /// The frame's depth with narrow holes given a depth guess (the points projected into
    /// targets with a baseline).
    guessed: Vec<f32>,
}

fn size_text(w: usize, h: usize, c: usize) -> String {
    format!("{w}x{h}x{c}")
}

impl Registrar {
    /// Precompute the tables of `rig`.
    pub fn new(rig: &Rig, options: &RegisterOptions) -> Result<Registrar, RegisterError> {
        options.validate()?;
        check_camera("depth", &rig.depth)?;
        check_camera("rgb", &rig.rgb)?;
        if !(rig.depth_factor.is_finite() && rig.depth_factor > 0.0) {
            return Err(RegisterError::InvalidRig(
                "depth_factor must be positive".into(),
            ));
        }
        if let Some(t) = &rig.thermal {
            check_camera("thermal", &t.camera)?;
        }
        let d = &rig.depth;
        let mut bearings = Vec::with_capacity(d.width * d.height);
        for v in 0..d.height {
            for u in 0..d.width {
                let b = d
                    .normalized(&Point2::new(u as f64, v as f64))
                    .filter(|n| n.x.is_finite() && n.y.is_finite())
                    .map(|n| [n.x as f32, n.y as f32])
                    .unwrap_or([f32::NAN; 2]);
                bearings.push(b);
            }
        }
        let rgb = Target::new(
            d,
            &bearings,
            &rig.rgb,
            &rig.rgb_from_depth,
            options.zbuffer_cell,
            options.max_depth,
        );
        let thermal = rig.thermal.as_ref().map(|t| {
            Target::new(
                d,
                &bearings,
                &t.camera,
                &t.thermal_from_depth,
                options.zbuffer_cell,
                options.max_depth,
            )
        });
        let display = match &rig.thermal {
            Some(t) if t.encoding.is_radiometric() => (0..=u16::MAX)
                .map(|c| t.grey_of(t.encoding.celsius_of_count(c).unwrap_or(t.temp_min)))
                .collect(),
            _ => Vec::new(),
        };
        Ok(Registrar {
            rig: *rig,
            options: *options,
            bearings,
            rgb,
            thermal,
            display,
            counts: Image::new(0, 0, 1),
            guessed: Vec::new(),
        })
    }

    /// The rig the tables were built for.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// The options in use.
    pub fn options(&self) -> &RegisterOptions {
        &self.options
    }

    /// The undistorted normalised coordinates `(x, y)` of depth pixel `(u, v)` (the ray
    /// `(x, y, 1)`), `None` outside the image or where the distortion could not be inverted.
    pub fn bearing(&self, u: usize, v: usize) -> Option<[f32; 2]> {
        if u >= self.rig.depth.width || v >= self.rig.depth.height {
            return None;
        }
        let b = self.bearings[v * self.rig.depth.width + u];
        (!b[0].is_nan()).then_some(b)
    }

    fn check(&self, raw: &RawFrame) -> Result<(), RegisterError> {
        let index = raw.index;
        let size = |image: &'static str, cam: &PinholeCamera, ch: usize, w, h, c| {
            if (w, h, c) != (cam.width, cam.height, ch) {
                Err(RegisterError::ImageSize {
                    index,
                    image,
                    expected: size_text(cam.width, cam.height, ch),
                    found: size_text(w, h, c),
                })
            } else {
                Ok(())
            }
        };
        let (d, c) = (&raw.depth, &raw.rgb);
        size("depth", &self.rig.depth, 1, d.width, d.height, d.channels)?;
        if d.data.len() != d.width * d.height {
            return Err(RegisterError::ImageSize {
                index,
                image: "depth",
                expected: format!("{} samples", d.width * d.height),
                found: format!("{} samples", d.data.len()),
            });
        }
        size("rgb", &self.rig.rgb, 3, c.width, c.height, c.channels)?;
        if c.data.len() != c.width * c.height * 3 {
            return Err(RegisterError::ImageSize {
                index,
                image: "rgb",
                expected: format!("{} samples", c.width * c.height * 3),
                found: format!("{} samples", c.data.len()),
            });
        }
        match (&self.rig.thermal, &raw.thermal) {
            (Some(t), Some(img)) => {
                let (w, h) = img.size();
                size("thermal", &t.camera, 1, w, h, img.channels())?;
                if img.len() != w * h {
                    return Err(RegisterError::ImageSize {
                        index,
                        image: "thermal",
                        expected: format!("{} samples", w * h),
                        found: format!("{} samples", img.len()),
                    });
                }
                if img.bits() == 16 && !t.encoding.is_radiometric() {
                    return Err(RegisterError::ThermalEncoding {
                        index,
                        message: "the thermal image has 16-bit counts but the rig gives no \
                                  unit for them (thermal_encoding: radiometric16)",
                    });
                }
                if img.bits() == 8 && t.encoding.is_radiometric() {
                    return Err(RegisterError::ThermalEncoding {
                        index,
                        message: "the thermal image is 8-bit but the rig declares 16-bit \
                                  radiometric counts",
                    });
                }
            }
            (Some(_), None) => return Err(RegisterError::MissingThermal { index }),
            (None, Some(_)) => return Err(RegisterError::UnexpectedThermal { index }),
            (None, None) => {}
        }
        Ok(())
    }

    /// Register one frame into a new RDH frame.
    pub fn register(&mut self, raw: &RawFrame) -> Result<RdhFrame, RegisterError> {
        let (w, h) = (self.rig.depth.width, self.rig.depth.height);
        let mut out = RdhFrame {
            timestamp: raw.timestamp,
            depth: DepthImage::new(w, h, 1),
            rgb: RgbImage::new(w, h, 3),
            rgb_valid: GrayImage::new(w, h, 1),
            thermal: GrayImage::new(w, h, 1),
            thermal_valid: GrayImage::new(w, h, 1),
        };
        self.register_into(raw, &mut out)?;
        Ok(out)
    }

    /// Register one frame into a new RDH frame, and its radiometric thermal counts into
    /// `counts` (see [`Registrar::register_radiometric_into`]).
    pub fn register_radiometric(
        &mut self,
        raw: &RawFrame,
        counts: &mut Image<u16>,
    ) -> Result<RdhFrame, RegisterError> {
        let (w, h) = (self.rig.depth.width, self.rig.depth.height);
        let mut out = RdhFrame {
            timestamp: raw.timestamp,
            depth: DepthImage::new(w, h, 1),
            rgb: RgbImage::new(w, h, 3),
            rgb_valid: GrayImage::new(w, h, 1),
            thermal: GrayImage::new(w, h, 1),
            thermal_valid: GrayImage::new(w, h, 1),
        };
        self.register_impl(raw, &mut out, counts)?;
        Ok(out)
    }

    /// Register one frame into `out`, reusing its buffers (resized when their size differs).
    /// Every pixel of `out` is overwritten. On error `out` is left unchanged. A radiometric
    /// thermal image's counts are registered too but only shown in `out.thermal` (8-bit);
    /// [`Registrar::register_radiometric_into`] keeps them.
    pub fn register_into(
        &mut self,
        raw: &RawFrame,
        out: &mut RdhFrame,
    ) -> Result<(), RegisterError> {
        let mut counts = std::mem::replace(&mut self.counts, Image::new(0, 0, 1));
        let r = self.register_impl(raw, out, &mut counts);
        self.counts = counts;
        r
    }

    /// [`Registrar::register_into`], and the registered 16-bit counts of a radiometric thermal
    /// image into `counts` (depth-frame sized; valid where `out.thermal_valid` is; all 0 for
    /// an 8-bit thermal image or none).
    pub fn register_radiometric_into(
        &mut self,
        raw: &RawFrame,
        out: &mut RdhFrame,
        counts: &mut Image<u16>,
    ) -> Result<(), RegisterError> {
        self.register_impl(raw, out, counts)
    }

    fn register_impl(
        &mut self,
        raw: &RawFrame,
        out: &mut RdhFrame,
        counts: &mut Image<u16>,
    ) -> Result<(), RegisterError> {
        self.check(raw)?;
        let (w, h) = (self.rig.depth.width, self.rig.depth.height);
        let n = w * h;
        let reshape = |img: &mut GrayImage, c: usize| {
            img.width = w;
            img.height = h;
            img.channels = c;
            img.data.resize(n * c, 0);
        };
        out.timestamp = raw.timestamp;
        out.depth.width = w;
        out.depth.height = h;
        out.depth.channels = 1;
        out.depth.data.resize(n, 0.0);
        reshape(&mut out.rgb, 3);
        reshape(&mut out.rgb_valid, 1);
        reshape(&mut out.thermal, 1);
        reshape(&mut out.thermal_valid, 1);
        counts.width = w;
        counts.height = h;
        counts.channels = 1;
        counts.data.resize(n, 0);
        let scale = (1.0 / self.rig.depth_factor) as f32;
        for (o, &d) in out.depth.data.iter_mut().zip(&raw.depth.data) {
            let z = d as f32 * scale;
            *o = if z <= self.options.max_depth { z } else { 0.0 };
        }
        let o = self.options;
        let occlusion = o
            .occlusion
            .then_some((o.occlusion_tolerance, o.occlusion_tolerance_rel));
        let baseline_target =
            !self.rgb.identity || self.thermal.as_ref().is_some_and(|t| !t.identity);
        let projected: &[f32] = if baseline_target && o.hole_fill > 0 {
            holes::fill_narrow_holes(&out.depth.data, w, o.hole_fill, &mut self.guessed);
            &self.guessed
        } else {
            &out.depth.data
        };
        if self.rgb.identity {
            // Pixel for pixel the depth camera: the colour of a depth hole is known without
            // its depth. Kinect holes sit on the edges of objects, where the corners are;
            // blanking them would take a third of the keypoints that ORB-SLAM keeps as
            // monocular features.
            out.rgb.data.copy_from_slice(&raw.rgb.data);
            out.rgb_valid.data.fill(255);
        } else {
            self.rgb.project_all(projected, w, o.occlusion);
            self.rgb.sample::<3>(
                (projected, w),
                &raw.rgb.data,
                o.rgb_sampling,
                occlusion,
                &mut out.rgb.data,
                &mut out.rgb_valid.data,
            );
        }
        if !matches!(raw.thermal, Some(ThermalImage::Counts16(_))) {
            counts.data.fill(0);
        }
        match (self.thermal.as_mut(), raw.thermal.as_ref()) {
            (Some(t), Some(ThermalImage::Counts16(img))) => {
                if t.identity {
                    for ((o, ok), (&c, &z)) in counts
                        .data
                        .iter_mut()
                        .zip(out.thermal_valid.data.iter_mut())
                        .zip(img.data.iter().zip(&out.depth.data))
                    {
                        let seen = z > 0.0;
                        *o = if seen { c } else { 0 };
                        *ok = if seen { 255 } else { 0 };
                    }
                } else {
                    t.project_all(projected, w, o.occlusion);
                    t.sample16(
                        (projected, w),
                        &img.data,
                        o.thermal_sampling,
                        occlusion,
                        &mut counts.data,
                        &mut out.thermal_valid.data,
                    );
                }
                let display = &self.display;
                for ((g, &c), &ok) in out
                    .thermal
                    .data
                    .iter_mut()
                    .zip(&counts.data)
                    .zip(&out.thermal_valid.data)
                {
                    *g = if ok > 0 {
                        display.get(c as usize).copied().unwrap_or(0)
                    } else {
                        0
                    };
                }
            }
            (Some(t), Some(ThermalImage::Grey8(img))) if t.identity => {
                for ((o, ok), (&g, &z)) in out
                    .thermal
                    .data
                    .iter_mut()
                    .zip(out.thermal_valid.data.iter_mut())
                    .zip(img.data.iter().zip(&out.depth.data))
                {
                    let seen = z > 0.0;
                    *o = if seen { g } else { 0 };
                    *ok = if seen { 255 } else { 0 };
                }
            }
            (Some(t), Some(ThermalImage::Grey8(img))) => {
                t.project_all(projected, w, o.occlusion);
                t.sample::<1>(
                    (projected, w),
                    &img.data,
                    o.thermal_sampling,
                    occlusion,
                    &mut out.thermal.data,
                    &mut out.thermal_valid.data,
                );
            }
            _ => {
                out.thermal.data.fill(0);
                out.thermal_valid.data.fill(0);
            }
        }
        Ok(())
    }
}

/// Register one frame (builds the rig's tables each call; use [`Registrar`] for sequences).
pub fn register_frame(
    rig: &Rig,
    raw: &RawFrame,
    opts: &RegisterOptions,
) -> Result<RdhFrame, RegisterError> {
    Registrar::new(rig, opts)?.register(raw)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use rdh_core::image::{DepthMmImage, GrayImage, Image, RgbImage};
    use rdh_core::{Distortion, Pose};
    use target::monotonic_radius;

    fn same_camera_rig() -> Rig {
        let cam = PinholeCamera::new(64, 48, [58.5, 58.5, 32.0, 24.0], Distortion::NONE);
        Rig {
            depth: cam,
            depth_factor: 1000.0,
            rgb: cam,
            rgb_from_depth: Pose::identity(),
            thermal: None,
        }
    }

    #[test]
    fn same_camera_copies_colour_also_where_depth_is_missing() {
        let rig = same_camera_rig();
        let mut rgb = RgbImage::new(64, 48, 3);
        for (i, v) in rgb.data.iter_mut().enumerate() {
            *v = (i % 251) as u8;
        }
        let mut depth = DepthMmImage::new(64, 48, 1);
        for (i, d) in depth.data.iter_mut().enumerate() {
            *d = if i % 7 == 0 { 0 } else { 1500 };
        }
        let raw = RawFrame {
            index: 0,
            timestamp: 1.0,
            rgb: rgb.clone(),
            depth,
            thermal: None,
        };
        let f = register_frame(&rig, &raw, &RegisterOptions::default()).unwrap();
        for i in 0..64 * 48 {
            // A depth hole keeps its colour (valid) and stays without depth.
            assert_eq!(f.rgb_valid.data[i], 255);
            assert_eq!(&f.rgb.data[3 * i..3 * i + 3], &rgb.data[3 * i..3 * i + 3]);
            assert_eq!(f.depth.data[i] > 0.0, i % 7 != 0);
            assert_eq!(f.thermal_valid.data[i], 0);
        }
        assert!((f.depth.data[1] - 1.5).abs() < 1e-6);
    }

    /// Every vector variant the CPU runs gives the baseline's output, bit for bit.
    #[test]
    fn simd_variants_agree_with_the_baseline() {
        use simd::Simd;
        let rig = Rig::paper();
        let (w, h) = (rig.depth.width, rig.depth.height);
        let mut depth = DepthMmImage::new(w, h, 1);
        for (i, d) in depth.data.iter_mut().enumerate() {
            let (x, y) = (i % w, i / w);
            let near = (200..300).contains(&x) && (100..380).contains(&y);
            *d = if i % 97 == 0 {
                0
            } else if near {
                1400
            } else {
                2500 + (x % 23) as u16 * 40
            };
        }
        let mut rgb = RgbImage::new(rig.rgb.width, rig.rgb.height, 3);
        for (i, v) in rgb.data.iter_mut().enumerate() {
            *v = (i.wrapping_mul(2654435761) >> 13) as u8;
        }
        let t = rig.thermal.unwrap().camera;
        let mut thermal = GrayImage::new(t.width, t.height, 1);
        for (i, v) in thermal.data.iter_mut().enumerate() {
            *v = (i.wrapping_mul(40503) >> 7) as u8;
        }
        let raw = RawFrame {
            index: 0,
            timestamp: 0.0,
            rgb,
            depth,
            thermal: Some(thermal.into()),
        };
        let detected = Simd::detect();
        let mut variants = vec![Simd::Baseline];
        if matches!(detected, Simd::Avx2 | Simd::Avx512) {
            variants.push(Simd::Avx2);
        }
        if detected == Simd::Avx512 {
            variants.push(Simd::Avx512);
        }
        for sampling in [Sampling::Bilinear, Sampling::Nearest] {
            let o = RegisterOptions {
                rgb_sampling: sampling,
                thermal_sampling: sampling,
                ..RegisterOptions::default()
            };
            let mut frames = Vec::new();
            for &v in &variants {
                let mut reg = Registrar::new(&rig, &o).unwrap();
                reg.rgb.force_simd(v);
                if let Some(t) = reg.thermal.as_mut() {
                    t.force_simd(v);
                }
                frames.push(reg.register(&raw).unwrap());
            }
            let base = &frames[0];
            assert!(base.rgb_valid.data.iter().filter(|v| **v > 0).count() > w * h / 2);
            assert!(base.thermal_valid.data.iter().any(|v| *v > 0));
            for f in &frames[1..] {
                assert_eq!(f.rgb.data, base.rgb.data);
                assert_eq!(f.rgb_valid.data, base.rgb_valid.data);
                assert_eq!(f.thermal.data, base.thermal.data);
                assert_eq!(f.thermal_valid.data, base.thermal_valid.data);
            }
        }
    }

    /// 16-bit counts that are a linear function of an 8-bit image register to the same
    /// function of the registered 8-bit image (up to the 8-bit path's rounding), with the
    /// same validity; the 8-bit display of the counts follows the calibration's window.
    #[test]
    fn radiometric_counts_register_like_grey_values() {
        let rig = Rig::paper();
        let (w, h) = (rig.depth.width, rig.depth.height);
        let mut depth = DepthMmImage::new(w, h, 1);
        for (i, d) in depth.data.iter_mut().enumerate() {
            let x = i % w;
            *d = if i % 89 == 0 {
                0
            } else {
                1800 + (x % 31) as u16 * 25
            };
        }
        let t = rig.thermal.unwrap().camera;
        let mut grey = GrayImage::new(t.width, t.height, 1);
        for (i, v) in grey.data.iter_mut().enumerate() {
            let (x, y) = (i % t.width, i / t.width);
            *v = ((x / 3 + 2 * (y / 5)) % 256) as u8;
        }
        let counts: Vec<u16> = grey.data.iter().map(|g| 29315 + 10 * *g as u16).collect();
        let counts = Image::from_vec(t.width, t.height, 1, counts).unwrap();
        let raw = |thermal: ThermalImage| RawFrame {
            index: 0,
            timestamp: 0.0,
            rgb: RgbImage::new(rig.rgb.width, rig.rgb.height, 3),
            depth: depth.clone(),
            thermal: Some(thermal),
        };
        let mut radiometric = rig;
        if let Some(t) = radiometric.thermal.as_mut() {
            t.encoding = rdh_core::ThermalEncoding::Radiometric16 {
                kelvin_per_count: 0.01,
                kelvin_offset: 0.0,
            };
        }
        for sampling in [Sampling::Bilinear, Sampling::Nearest] {
            let o = RegisterOptions {
                thermal_sampling: sampling,
                ..RegisterOptions::default()
            };
            let f8 = register_frame(&rig, &raw(grey.clone().into()), &o).unwrap();
            let mut reg = Registrar::new(&radiometric, &o).unwrap();
            let mut reg_counts = Image::new(0, 0, 1);
            let f16 = reg
                .register_radiometric(&raw(counts.clone().into()), &mut reg_counts)
                .unwrap();
            assert_eq!(f16.thermal_valid.data, f8.thermal_valid.data);
            let valid = f8.thermal_valid.data.iter().filter(|v| **v > 0).count();
            assert!(valid > 10_000, "{valid}");
            let mut worst = 0i32;
            for k in 0..w * h {
                if f8.thermal_valid.data[k] == 0 {
                    assert_eq!(reg_counts.data[k], 0);
                    continue;
                }
                let expected = 29315 + 10 * f8.thermal.data[k] as i32;
                worst = worst.max((reg_counts.data[k] as i32 - expected).abs());
                // Display: black-hot over 20–45 °C.
                let c = (reg_counts.data[k] as f64) * 0.01 - 273.15;
                let shown = (255.0 * (45.0 - c) / 25.0).clamp(0.0, 255.0);
                assert!(
                    (f16.thermal.data[k] as f64 - shown).abs() <= 0.5 + 1e-9,
                    "pixel {k}: {} for {shown}",
                    f16.thermal.data[k]
                );
            }
            // Nearest: exact; bilinear: the 8-bit path rounds to a grey level (10 counts).
            let bound = if sampling == Sampling::Nearest { 0 } else { 6 };
            assert!(worst <= bound, "{sampling:?}: {worst} counts off");
            // The counts of an 8-bit rig, or of none, are all zero.
            let mut none = Image::new(0, 0, 1);
            let mut reg8 = Registrar::new(&rig, &o).unwrap();
            reg8.register_radiometric(&raw(grey.clone().into()), &mut none)
                .unwrap();
            assert!(none.data.iter().all(|c| *c == 0) && none.data.len() == w * h);
            // Bit depth and encoding must agree.
            let e = reg8.register(&raw(counts.clone().into())).unwrap_err();
            assert!(matches!(e, RegisterError::ThermalEncoding { .. }), "{e}");
            let e = reg.register(&raw(grey.clone().into())).unwrap_err();
            assert!(matches!(e, RegisterError::ThermalEncoding { .. }), "{e}");
        }
    }

    #[test]
    fn monotonic_radius_of_folding_lens_is_finite() {
        let mut cam = PinholeCamera::new(10, 10, [10.0, 10.0, 5.0, 5.0], Distortion::NONE);
        assert!(monotonic_radius(&cam).is_infinite());
        cam.distortion.k1 = -0.5;
        let r = monotonic_radius(&cam);
        // d/dr (r - 0.5 r^3) = 1 - 1.5 r^2 = 0 at r = 0.816.
        assert!((r - 0.8165).abs() < 0.002, "{r}");
    }

    #[test]
    fn bad_options_and_rigs_are_errors() {
        let rig = same_camera_rig();
        let o = RegisterOptions {
            zbuffer_cell: 0.5,
            ..RegisterOptions::default()
        };
        assert!(matches!(
            Registrar::new(&rig, &o),
            Err(RegisterError::InvalidOptions(_))
        ));
        let mut bad = rig;
        bad.rgb.fx = 0.0;
        assert!(matches!(
            Registrar::new(&bad, &RegisterOptions::default()),
            Err(RegisterError::InvalidRig(_))
        ));
    }
}
