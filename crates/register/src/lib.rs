//! rdhslam registration: the RGB and thermal images resampled into the depth camera's frame,
//! giving an RDH frame (paper §1.4, eq. 11–13; DESIGN §1.2).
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
//!    ([`Sampling`]), clamping the 2x2 neighbourhood at the image border.
//!
//! Every output pixel is written on every frame: a pixel without depth, without a valid
//! bearing, outside a camera's view or occluded holds 0 and validity 0 (never a stale or
//! guessed value). A rig without a thermal camera gives an all-zero thermal image and
//! validity. When the colour camera *is* the depth camera (identity extrinsics, same
//! intrinsics, distortion and size, as in 7-Scenes' registered data), colour is copied pixel
//! for pixel with no resampling and no occlusion test.
//!
//! Assumptions: the three images are taken at the same instant (moving people are where the
//! depth camera saw them); depth is the distance along the depth camera's optical axis.

use nalgebra::Point2;
use rdh_core::image::{DepthImage, GrayImage, RgbImage};
use rdh_core::{PinholeCamera, Pose, RawFrame, RdhFrame, Rig};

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
        Ok(())
    }
}

/// A depth pixel seen by a target camera: where it lands and at what depth.
#[derive(Debug, Clone, Copy)]
struct Seen {
    /// Depth pixel index.
    i: u32,
    /// Z-buffer cell.
    cell: u32,
    u: f32,
    v: f32,
    z: f32,
}

/// One target camera (colour or thermal) with its per-rig tables and per-frame scratch.
#[derive(Debug, Clone)]
struct Target {
    width: usize,
    height: usize,
    t: [f32; 3],
    k: [f32; 4],
    dist: [f32; 5],
    has_distortion: bool,
    /// Largest accepted squared radius of undistorted normalised coordinates.
    r2_max: f32,
    /// Pixel-for-pixel the depth camera.
    identity: bool,
    /// Target pixels per z-buffer cell, and the grid.
    cell_inv: f32,
    grid_w: usize,
    grid_h: usize,
    /// Per depth pixel, the depth camera's ray `(x, y, 1)` rotated into the target camera
    /// (`R (x, y, 1)`, one array per coordinate), so `P_x = z_d · ray + t`; NaN where the
    /// depth pixel has no bearing. Empty for an identity target.
    ray_x: Vec<f32>,
    ray_y: Vec<f32>,
    ray_z: Vec<f32>,
    /// Per-frame scratch: one depth row's projections (u, v, target depth or 0).
    row_u: Vec<f32>,
    row_v: Vec<f32>,
    row_z: Vec<f32>,
    zbuf: Vec<f32>,
    /// The depth pixels this target sees this frame, in pixel order.
    seen: Vec<Seen>,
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

/// The radius (undistorted, normalised) up to which the radial model is monotonic, i.e.
/// `d/dr (r · radial(r)) > 0`; infinity when it always is (scanned up to r = 10).
fn monotonic_radius(cam: &PinholeCamera) -> f64 {
    let d = cam.distortion;
    let mut r: f64 = 0.0;
    while r < 10.0 {
        let r2 = r * r;
        let deriv = 1.0 + 3.0 * d.k1 * r2 + 5.0 * d.k2 * r2 * r2 + 7.0 * d.k3 * r2 * r2 * r2;
        if deriv <= 0.0 {
            return r;
        }
        r += 0.001;
    }
    f64::INFINITY
}

impl Target {
    fn new(
        depth: &PinholeCamera,
        bearings: &[[f32; 2]],
        cam: &PinholeCamera,
        target_from_depth: &Pose,
        cell_factor: f32,
    ) -> Target {
        let rot = target_from_depth.rotation.to_rotation_matrix().into_inner();
        let tr = target_from_depth.translation.vector;
        let identity =
            cam == depth && target_from_depth.rotation.angle() < 1e-9 && tr.norm() < 1e-9;
        let d = cam.distortion.to_array();
        // Accept radii up to where the model stops being monotonic (or 3x the image's
        // half-diagonal in normalised units when that is smaller: farther points never land
        // inside the image with a sane lens).
        let half_diag =
            ((cam.width as f64 / cam.fx).powi(2) + (cam.height as f64 / cam.fy).powi(2)).sqrt();
        let r_max = monotonic_radius(cam).min(3.0 * half_diag);
        let ratio = (cam.fx / depth.fx).max(1.0) as f32;
        let cell = (ratio * cell_factor).max(1.0);
        let grid_w = ((cam.width as f32 / cell).ceil() as usize).max(1) + 1;
        let grid_h = ((cam.height as f32 / cell).ceil() as usize).max(1) + 1;
        let n = if identity { 0 } else { bearings.len() };
        let (mut ray_x, mut ray_y, mut ray_z) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        if !identity {
            for b in bearings {
                let (x, y) = (b[0] as f64, b[1] as f64);
                let ray = |r: usize| (rot[(r, 0)] * x + rot[(r, 1)] * y + rot[(r, 2)]) as f32;
                // NaN bearings stay NaN, so their target depth fails every test.
                ray_x.push(ray(0));
                ray_y.push(ray(1));
                ray_z.push(ray(2));
            }
        }
        Target {
            width: cam.width,
            height: cam.height,
            t: [tr.x as f32, tr.y as f32, tr.z as f32],
            k: [cam.fx as f32, cam.fy as f32, cam.cx as f32, cam.cy as f32],
            dist: d.map(|v| v as f32),
            has_distortion: !cam.distortion.is_zero(),
            r2_max: (r_max * r_max).min(f32::MAX as f64) as f32,
            identity,
            cell_inv: 1.0 / cell,
            grid_w,
            grid_h,
            ray_x,
            ray_y,
            ray_z,
            row_u: Vec::new(),
            row_v: Vec::new(),
            row_z: Vec::new(),
            zbuf: Vec::new(),
            seen: Vec::new(),
        }
    }

    /// Project one depth row (`z`, starting at depth pixel `base`) into the row scratch:
    /// target (u, v) and target depth, 0 where not seen. Branch-free so it vectorises.
    #[inline(always)]
    fn project_row<const DISTORT: bool>(&mut self, base: usize, z: &[f32]) {
        let n = z.len();
        let [t0, t1, t2] = self.t;
        let [fx, fy, cx, cy] = self.k;
        let [k1, k2, p1, p2, k3] = self.dist;
        let (umax, vmax) = (self.width as f32 - 0.5, self.height as f32 - 0.5);
        let r2_max = self.r2_max;
        let ax = &self.ray_x[base..base + n];
        let ay = &self.ray_y[base..base + n];
        let az = &self.ray_z[base..base + n];
        let ou = &mut self.row_u[..n];
        let ov = &mut self.row_v[..n];
        let oz = &mut self.row_z[..n];
        for j in 0..n {
            let zi = z[j];
            let zt = zi * az[j] + t2;
            let xt = zi * ax[j] + t0;
            let yt = zi * ay[j] + t1;
            let inv = 1.0 / zt;
            let (mut xn, mut yn) = (xt * inv, yt * inv);
            let rr = xn * xn + yn * yn;
            if DISTORT {
                let radial = 1.0 + rr * (k1 + rr * (k2 + rr * k3));
                let xd = xn * radial + 2.0 * p1 * xn * yn + p2 * (rr + 2.0 * xn * xn);
                let yd = yn * radial + p1 * (rr + 2.0 * yn * yn) + 2.0 * p2 * xn * yn;
                xn = xd;
                yn = yd;
            }
            let u = fx * xn + cx;
            let v = fy * yn + cy;
            // NaN (no bearing) fails every comparison.
            let ok = (zi > 0.0)
                & (zt > 1e-4)
                & (rr <= r2_max)
                & (u >= -0.5)
                & (v >= -0.5)
                & (u < umax)
                & (v < vmax);
            ou[j] = u;
            ov[j] = v;
            oz[j] = if ok { zt } else { 0.0 };
        }
    }

    /// Project every lifted depth pixel, collect the seen ones in `seen` and, with
    /// `occlusion`, splat their depths into the z-buffer.
    fn project_all(&mut self, z: &[f32], depth_width: usize, occlusion: bool) {
        self.seen.clear();
        if self.identity {
            return;
        }
        if occlusion {
            self.zbuf.clear();
            self.zbuf.resize(self.grid_w * self.grid_h, f32::INFINITY);
        }
        self.row_u.resize(depth_width, 0.0);
        self.row_v.resize(depth_width, 0.0);
        self.row_z.resize(depth_width, 0.0);
        let (gw, gh) = (self.grid_w, self.grid_h);
        let cell_inv = self.cell_inv;
        for (row, zrow) in z.chunks_exact(depth_width).enumerate() {
            let base = row * depth_width;
            if self.has_distortion {
                self.project_row::<true>(base, zrow);
            } else {
                self.project_row::<false>(base, zrow);
            }
            let rows = self.row_u.iter().zip(&self.row_v).zip(&self.row_z);
            for (j, ((&u, &v), &zt)) in rows.enumerate() {
                if zt > 0.0 {
                    let gx = ((u + 0.5) * cell_inv) as usize;
                    let gy = ((v + 0.5) * cell_inv) as usize;
                    let cell = gy.min(gh - 1) * gw + gx.min(gw - 1);
                    if occlusion {
                        let c = &mut self.zbuf[cell];
                        if zt < *c {
                            *c = zt;
                        }
                    }
                    self.seen.push(Seen {
                        i: (base + j) as u32,
                        cell: cell as u32,
                        u,
                        v,
                        z: zt,
                    });
                }
            }
        }
    }

    /// Sample `image` (`C` channels interleaved) at every seen, unoccluded point into `out`
    /// and `valid`; every other pixel gets 0.
    // Per-channel loops with a constant count avoid a memmove call per pixel.
    #[allow(clippy::manual_memcpy)]
    fn sample<const C: usize>(
        &self,
        image: &[u8],
        sampling: Sampling,
        occlusion: Option<(f32, f32)>,
        out: &mut [u8],
        valid: &mut [u8],
    ) {
        out.fill(0);
        valid.fill(0);
        let (w, h) = (self.width, self.height);
        let (occlusion, tol_abs, tol_rel) = match occlusion {
            Some((a, r)) => (true, a, r),
            None => (false, 0.0, 0.0),
        };
        for s in &self.seen {
            let Seen { i, cell, u, v, z } = *s;
            if occlusion && z > self.zbuf[cell as usize] + tol_abs + tol_rel * z {
                continue;
            }
            let i = i as usize;
            valid[i] = 255;
            let o = &mut out[i * C..i * C + C];
            match sampling {
                Sampling::Nearest => {
                    let x = ((u + 0.5) as usize).min(w - 1);
                    let y = ((v + 0.5) as usize).min(h - 1);
                    let s = (y * w + x) * C;
                    let p = &image[s..s + C];
                    for c in 0..C {
                        o[c] = p[c];
                    }
                }
                Sampling::Bilinear => {
                    let uf = u.max(0.0);
                    let vf = v.max(0.0);
                    let x0 = (uf as usize).min(w - 1);
                    let y0 = (vf as usize).min(h - 1);
                    let x1 = (x0 + 1).min(w - 1);
                    let y1 = (y0 + 1).min(h - 1);
                    let ax = (uf - x0 as f32).min(1.0);
                    let ay = (vf - y0 as f32).min(1.0);
                    let w00 = (1.0 - ax) * (1.0 - ay);
                    let w10 = ax * (1.0 - ay);
                    let w01 = (1.0 - ax) * ay;
                    let w11 = ax * ay;
                    let (s00, s10) = ((y0 * w + x0) * C, (y0 * w + x1) * C);
                    let (s01, s11) = ((y1 * w + x0) * C, (y1 * w + x1) * C);
                    let (p00, p10) = (&image[s00..s00 + C], &image[s10..s10 + C]);
                    let (p01, p11) = (&image[s01..s01 + C], &image[s11..s11 + C]);
                    for c in 0..C {
                        let val = w00 * p00[c] as f32
                            + w10 * p10[c] as f32
                            + w01 * p01[c] as f32
                            + w11 * p11[c] as f32;
                        o[c] = (val + 0.5) as u8;
                    }
                }
            }
        }
    }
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
        );
        let thermal = rig.thermal.as_ref().map(|t| {
            Target::new(
                d,
                &bearings,
                &t.camera,
                &t.thermal_from_depth,
                options.zbuffer_cell,
            )
        });
        Ok(Registrar {
            rig: *rig,
            options: *options,
            bearings,
            rgb,
            thermal,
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
                size("thermal", &t.camera, 1, img.width, img.height, img.channels)?;
                if img.data.len() != img.width * img.height {
                    return Err(RegisterError::ImageSize {
                        index,
                        image: "thermal",
                        expected: format!("{} samples", img.width * img.height),
                        found: format!("{} samples", img.data.len()),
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

    /// Register one frame into `out`, reusing its buffers (resized when their size differs).
    /// Every pixel of `out` is overwritten. On error `out` is left unchanged.
    pub fn register_into(
        &mut self,
        raw: &RawFrame,
        out: &mut RdhFrame,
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
        let scale = (1.0 / self.rig.depth_factor) as f32;
        for (o, &d) in out.depth.data.iter_mut().zip(&raw.depth.data) {
            let z = d as f32 * scale;
            *o = if z <= self.options.max_depth { z } else { 0.0 };
        }
        let o = self.options;
        let occlusion = o
            .occlusion
            .then_some((o.occlusion_tolerance, o.occlusion_tolerance_rel));
        if self.rgb.identity {
            // Pixel for pixel the depth camera: copy where there is depth.
            let pixels = out
                .rgb
                .data
                .chunks_exact_mut(3)
                .zip(raw.rgb.data.chunks_exact(3));
            let rest = out.rgb_valid.data.iter_mut().zip(&out.depth.data);
            for ((o, p), (ok, &z)) in pixels.zip(rest) {
                if z > 0.0 {
                    o.copy_from_slice(p);
                    *ok = 255;
                } else {
                    o.fill(0);
                    *ok = 0;
                }
            }
        } else {
            self.rgb.project_all(&out.depth.data, w, o.occlusion);
            self.rgb.sample::<3>(
                &raw.rgb.data,
                o.rgb_sampling,
                occlusion,
                &mut out.rgb.data,
                &mut out.rgb_valid.data,
            );
        }
        match (self.thermal.as_mut(), raw.thermal.as_ref()) {
            (Some(t), Some(img)) if t.identity => {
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
            (Some(t), Some(img)) => {
                t.project_all(&out.depth.data, w, o.occlusion);
                t.sample::<1>(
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
    use rdh_core::image::DepthMmImage;
    use rdh_core::Distortion;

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
    fn same_camera_copies_colour_where_depth_is_valid() {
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
            if i % 7 == 0 {
                assert_eq!(f.rgb_valid.data[i], 0);
                assert_eq!(&f.rgb.data[3 * i..3 * i + 3], &[0, 0, 0]);
            } else {
                assert_eq!(f.rgb_valid.data[i], 255);
                assert_eq!(&f.rgb.data[3 * i..3 * i + 3], &rgb.data[3 * i..3 * i + 3]);
            }
            assert_eq!(f.thermal_valid.data[i], 0);
        }
        assert!((f.depth.data[1] - 1.5).abs() < 1e-6);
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
