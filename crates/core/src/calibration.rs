//! The rig calibration file: OpenCV FileStorage YAML (`%YAML:1.0`), read and written through
//! OpenCV, so `cv::FileStorage` in C++ or Python reads it unchanged.
//!
//! Keys (every one is required unless marked optional; a missing key is an error naming it):
//!
//! | key | type | meaning |
//! |---|---|---|
//! | `depth_width`, `depth_height` | int | depth (IR) image size; the SLAM frame is the depth camera |
//! | `depth_K` | 3x3 double | depth intrinsics, pixels |
//! | `depth_distortion` | 1x5 double | k1 k2 p1 p2 k3 (OpenCV order) |
//! | `depth_factor` | double | depth PNG units per metre (1000 = millimetres) |
//! | `rgb_width`, `rgb_height`, `rgb_K`, `rgb_distortion` | | the colour camera, as above |
//! | `R_d_rgb`, `t_d_rgb` | 3x3, 3x1 double | depth→RGB: `p_in_rgb = R p_in_depth + t`, metres |
//! | `thermal_width`, `thermal_height`, `thermal_K`, `thermal_distortion` | | optional thermal camera, as above |
//! | `R_d_t`, `t_d_t` | 3x3, 3x1 double | depth→thermal, metres (required with a thermal camera) |
//! | `thermal_encoding` | string | optional: `agc8` (default: 8-bit grey video) or `radiometric16` (16-bit counts that are temperatures) |
//! | `thermal_kelvin_per_count` | double | kelvin per count of a `radiometric16` image (FLIR TemperatureLinear: 0.01 or 0.1); required with `radiometric16` |
//! | `thermal_kelvin_offset` | double | optional, kelvin of count 0 (default 0): `T [K] = offset + count · kelvin_per_count` |
//! | `thermal_polarity` | string | `black_hot` (hot = dark, the FLIR T1040 default) or `white_hot` |
//! | `thermal_temp_min`, `thermal_temp_max` | double | °C mapped to the grey ends of the 8-bit range |
//!
//! With `radiometric16`, `thermal_polarity` and `thermal_temp_min`/`max` are optional and only
//! say how the images are shown in 8 bits (default black-hot over 15–40 °C).
//!
//! A rig without a thermal camera (an RGB-D set such as 7-Scenes) omits every `thermal_*`,
//! `R_d_t` and `t_d_t` key; giving some of them but not all is an error. Rotations are projected
//! onto SO(3) when read (the paper prints slightly non-orthonormal matrices); a matrix far from
//! a rotation is rejected.

use crate::atomic::write_atomic;
use crate::camera::{Distortion, PinholeCamera};
use crate::error::{CoreError, Result};
use crate::fs_yaml::{mode, Reader};
use crate::pose::Pose;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use opencv::core::{FileStorage, FileStorage_Mode, Mat};
use opencv::prelude::*;
use std::path::{Path, PathBuf};

/// How grey values of the 8-bit thermal image map to temperature.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ThermalPolarity {
    /// Hot is dark: grey 0 = `temp_max`, 255 = `temp_min`.
    BlackHot,
    /// Hot is bright: grey 255 = `temp_max`.
    WhiteHot,
}

impl ThermalPolarity {
    /// The file's spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            ThermalPolarity::BlackHot => "black_hot",
            ThermalPolarity::WhiteHot => "white_hot",
        }
    }

    /// Parse the file's spelling.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "black_hot" => Some(ThermalPolarity::BlackHot),
            "white_hot" => Some(ThermalPolarity::WhiteHot),
            _ => None,
        }
    }
}

/// What a pixel of the thermal camera's images is.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ThermalEncoding {
    /// 8-bit grey video: the camera's own mapping of temperature to grey (a fixed range, or
    /// automatic gain control that re-stretches every frame).
    #[default]
    Agc8,
    /// 16-bit counts proportional to temperature: `T [K] = kelvin_offset + count ·
    /// kelvin_per_count` (FLIR TemperatureLinear: 0.01 K or 0.1 K per count, offset 0).
    Radiometric16 {
        /// Kelvin per count (positive).
        kelvin_per_count: f64,
        /// Kelvin of count 0.
        kelvin_offset: f64,
    },
}

/// 0 °C in kelvin.
pub const ZERO_CELSIUS_IN_KELVIN: f64 = 273.15;

impl ThermalEncoding {
    /// The file's spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            ThermalEncoding::Agc8 => "agc8",
            ThermalEncoding::Radiometric16 { .. } => "radiometric16",
        }
    }

    /// True for 16-bit radiometric images.
    pub fn is_radiometric(&self) -> bool {
        matches!(self, ThermalEncoding::Radiometric16 { .. })
    }

    /// `(°C per count, °C of count 0)` of a radiometric encoding.
    pub fn celsius_scale(&self) -> Option<(f64, f64)> {
        match *self {
            ThermalEncoding::Agc8 => None,
            ThermalEncoding::Radiometric16 {
                kelvin_per_count,
                kelvin_offset,
            } => Some((kelvin_per_count, kelvin_offset - ZERO_CELSIUS_IN_KELVIN)),
        }
    }

    /// Temperature in °C of a radiometric count (`None` for 8-bit video).
    pub fn celsius_of_count(&self, count: u16) -> Option<f64> {
        self.celsius_scale().map(|(k, c0)| c0 + k * count as f64)
    }

    /// The count of a temperature in °C, rounded and clamped to 16 bits (`None` for 8-bit
    /// video).
    pub fn count_of_celsius(&self, celsius: f64) -> Option<u16> {
        self.celsius_scale()
            .map(|(k, c0)| ((celsius - c0) / k).round().clamp(0.0, 65535.0) as u16)
    }
}

/// The thermal camera of a rig.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalCamera {
    /// Intrinsics and distortion.
    pub camera: PinholeCamera,
    /// Depth→thermal extrinsics.
    pub thermal_from_depth: Pose,
    /// Grey-value polarity.
    pub polarity: ThermalPolarity,
    /// Temperature (°C) of the coldest grey end.
    pub temp_min: f64,
    /// Temperature (°C) of the hottest grey end.
    pub temp_max: f64,
    /// What a pixel of the camera's images is.
    pub encoding: ThermalEncoding,
}

impl ThermalCamera {
    /// Temperature in °C of an 8-bit grey value.
    pub fn temperature_of(&self, grey: u8) -> f64 {
        let s = grey as f64 / 255.0;
        let hot_share = match self.polarity {
            ThermalPolarity::BlackHot => 1.0 - s,
            ThermalPolarity::WhiteHot => s,
        };
        self.temp_min + hot_share * (self.temp_max - self.temp_min)
    }

    /// The 8-bit grey value showing a temperature in °C (the inverse of
    /// [`ThermalCamera::temperature_of`], rounded and clamped).
    pub fn grey_of(&self, celsius: f64) -> u8 {
        let s = (celsius - self.temp_min) / (self.temp_max - self.temp_min);
        let s = match self.polarity {
            ThermalPolarity::BlackHot => 1.0 - s,
            ThermalPolarity::WhiteHot => s,
        };
        (255.0 * s).round().clamp(0.0, 255.0) as u8
    }
}

/// Display window of radiometric images when the calibration gives none, °C.
pub const RADIOMETRIC_DISPLAY_RANGE: [f64; 2] = [15.0, 40.0];

/// A calibrated RGB-D(-thermal) rig. The reference frame is the depth camera's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rig {
    /// The depth (IR) camera.
    pub depth: PinholeCamera,
    /// Depth PNG units per metre.
    pub depth_factor: f64,
    /// The colour camera.
    pub rgb: PinholeCamera,
    /// Depth→RGB extrinsics.
    pub rgb_from_depth: Pose,
    /// The thermal camera, when the rig has one.
    pub thermal: Option<ThermalCamera>,
}

/// Project a 3x3 matrix onto the nearest rotation; `None` if it is far from one.
pub fn nearest_rotation(m: &Matrix3<f64>) -> Option<Rotation3<f64>> {
    let svd = m.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut r = u * v_t;
    // Written so that NaN fails: the SVD of a matrix of huge entries can overflow.
    if !(r.iter().all(|x| x.is_finite()) && r.determinant() > 0.0 && (r - m).norm() <= 0.05) {
        return None;
    }
    r = r.map(|x| if x.abs() < 1e-300 { 0.0 } else { x });
    Some(Rotation3::from_matrix_unchecked(r))
}

impl Reader<'_> {
    fn camera(&self, prefix: &str) -> Result<PinholeCamera> {
        let width = self.size(&format!("{prefix}_width"))?;
        let height = self.size(&format!("{prefix}_height"))?;
        let key = format!("{prefix}_K");
        let k = self.matrix(&key, 3, 3)?;
        if k[0] <= 0.0 || k[4] <= 0.0 {
            return Err(self.bad(&key, "focal lengths must be positive"));
        }
        let d = self.matrix(&format!("{prefix}_distortion"), 1, 5)?;
        Ok(PinholeCamera::new(
            width,
            height,
            [k[0], k[4], k[2], k[5]],
            Distortion::from_array([d[0], d[1], d[2], d[3], d[4]]),
        ))
    }

    fn extrinsics(&self, r_key: &str, t_key: &str) -> Result<Pose> {
        let r = Matrix3::from_row_slice(&self.matrix(r_key, 3, 3)?);
        let rotation = nearest_rotation(&r)
            .ok_or_else(|| self.bad(r_key, "is not close to a rotation matrix"))?;
        let t = self.matrix(t_key, 3, 1)?;
        Ok(Pose::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_rotation_matrix(&rotation),
        ))
    }
}

/// The keys of the thermal camera, all present or all absent (for 8-bit video).
const THERMAL_KEYS: [&str; 9] = [
    "thermal_width",
    "thermal_height",
    "thermal_K",
    "thermal_distortion",
    "R_d_t",
    "t_d_t",
    "thermal_polarity",
    "thermal_temp_min",
    "thermal_temp_max",
];

/// Optional keys that alone make a thermal section (so a partial one is reported).
const THERMAL_ENCODING_KEYS: [&str; 3] = [
    "thermal_encoding",
    "thermal_kelvin_per_count",
    "thermal_kelvin_offset",
];

/// Of [`THERMAL_KEYS`], the ones a radiometric camera may omit (they only set the display).
const DISPLAY_KEYS: [&str; 3] = ["thermal_polarity", "thermal_temp_min", "thermal_temp_max"];

impl Reader<'_> {
    fn encoding(&self) -> Result<ThermalEncoding> {
        let text = if self.has("thermal_encoding")? {
            self.text("thermal_encoding")?
        } else {
            "agc8".to_string()
        };
        match text.as_str() {
            "agc8" => {
                for key in ["thermal_kelvin_per_count", "thermal_kelvin_offset"] {
                    if self.has(key)? {
                        return Err(self.bad(
                            key,
                            "only applies to `thermal_encoding: radiometric16` (this file's \
                             thermal images are 8-bit video)",
                        ));
                    }
                }
                Ok(ThermalEncoding::Agc8)
            }
            "radiometric16" => {
                let key = "thermal_kelvin_per_count";
                if !self.has(key)? {
                    return Err(self.bad(
                        key,
                        "missing: `thermal_encoding: radiometric16` needs the kelvin per count \
                         (FLIR TemperatureLinear: 0.01 or 0.1)",
                    ));
                }
                let kelvin_per_count = self.real(key)?;
                if !(kelvin_per_count.is_finite() && kelvin_per_count > 0.0) {
                    return Err(self.bad(key, "must be a positive number of kelvin"));
                }
                let kelvin_offset = if self.has("thermal_kelvin_offset")? {
                    self.real("thermal_kelvin_offset")?
                } else {
                    0.0
                };
                if !kelvin_offset.is_finite() {
                    return Err(self.bad("thermal_kelvin_offset", "must be finite"));
                }
                Ok(ThermalEncoding::Radiometric16 {
                    kelvin_per_count,
                    kelvin_offset,
                })
            }
            other => Err(self.bad(
                "thermal_encoding",
                format!("`{other}`: expected agc8 or radiometric16"),
            )),
        }
    }
}

impl Rig {
    /// The rig has a thermal camera whose pixels are radiometric counts (16-bit), not 8-bit
    /// grey levels.
    pub fn has_radiometric_thermal(&self) -> bool {
        self.thermal.is_some_and(|t| t.encoding.is_radiometric())
    }

    /// Read a calibration file.
    pub fn read(path: &Path) -> Result<Rig> {
        let text = std::fs::read_to_string(path).map_err(|e| CoreError::io(path, e))?;
        Rig::parse(&text, path)
    }

    /// Parse the text of a calibration file; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Rig> {
        let r = Reader::open(text, path)?;
        let depth = r.camera("depth")?;
        let depth_factor = r.real("depth_factor")?;
        if depth_factor <= 0.0 {
            return Err(r.bad("depth_factor", "must be positive"));
        }
        let rgb = r.camera("rgb")?;
        let rgb_from_depth = r.extrinsics("R_d_rgb", "t_d_rgb")?;
        let present: Vec<bool> = THERMAL_KEYS
            .iter()
            .map(|k| r.has(k))
            .collect::<Result<_>>()?;
        let any_encoding_key = THERMAL_ENCODING_KEYS
            .iter()
            .map(|k| r.has(k))
            .collect::<Result<Vec<bool>>>()?
            .contains(&true);
        let thermal = if present.iter().any(|p| *p) || any_encoding_key {
            let encoding = r.encoding()?;
            let missing = present.iter().zip(THERMAL_KEYS).find(|(p, key)| {
                let optional = encoding.is_radiometric() && DISPLAY_KEYS.contains(key);
                !**p && !optional
            });
            if let Some((_, key)) = missing {
                return Err(CoreError::MissingKey {
                    path: path.to_path_buf(),
                    key: key.to_string(),
                });
            }
            let polarity = if r.has("thermal_polarity")? {
                let polarity_text = r.text("thermal_polarity")?;
                ThermalPolarity::parse(&polarity_text).ok_or_else(|| {
                    r.bad(
                        "thermal_polarity",
                        format!("`{polarity_text}`: expected black_hot or white_hot"),
                    )
                })?
            } else {
                ThermalPolarity::BlackHot
            };
            let [default_min, default_max] = RADIOMETRIC_DISPLAY_RANGE;
            let temp_min = if r.has("thermal_temp_min")? {
                r.real("thermal_temp_min")?
            } else {
                default_min
            };
            let temp_max = if r.has("thermal_temp_max")? {
                r.real("thermal_temp_max")?
            } else {
                default_max
            };
            if temp_max <= temp_min {
                return Err(r.bad("thermal_temp_max", "must be above thermal_temp_min"));
            }
            Some(ThermalCamera {
                camera: r.camera("thermal")?,
                thermal_from_depth: r.extrinsics("R_d_t", "t_d_t")?,
                polarity,
                temp_min,
                temp_max,
                encoding,
            })
        } else {
            None
        };
        Ok(Rig {
            depth,
            depth_factor,
            rgb,
            rgb_from_depth,
            thermal,
        })
    }

    /// The file's text (`%YAML:1.0`), produced by OpenCV's FileStorage writer.
    pub fn to_yaml(&self) -> Result<String> {
        let mut fs = FileStorage::new(
            "calibration.yaml",
            mode(&[
                FileStorage_Mode::WRITE,
                FileStorage_Mode::MEMORY,
                FileStorage_Mode::FORMAT_YAML,
            ]),
            "",
        )?;
        fs.write_comment(
            "rdhslam rig calibration; the reference frame is the depth (IR) camera",
            false,
        )?;
        write_camera(&mut fs, "depth", &self.depth)?;
        fs.write_f64("depth_factor", self.depth_factor)?;
        write_camera(&mut fs, "rgb", &self.rgb)?;
        fs.write_comment(
            "depth->rgb: p_in_rgb = R_d_rgb * p_in_depth + t_d_rgb (metres)",
            false,
        )?;
        write_extrinsics(&mut fs, "R_d_rgb", "t_d_rgb", &self.rgb_from_depth)?;
        if let Some(t) = &self.thermal {
            write_camera(&mut fs, "thermal", &t.camera)?;
            fs.write_comment(
                "depth->thermal: p_in_thermal = R_d_t * p_in_depth + t_d_t (metres)",
                false,
            )?;
            write_extrinsics(&mut fs, "R_d_t", "t_d_t", &t.thermal_from_depth)?;
            fs.write_str("thermal_polarity", t.polarity.as_str())?;
            fs.write_f64("thermal_temp_min", t.temp_min)?;
            fs.write_f64("thermal_temp_max", t.temp_max)?;
            // 8-bit video is the default: its files keep the keys they always had.
            if let ThermalEncoding::Radiometric16 {
                kelvin_per_count,
                kelvin_offset,
            } = t.encoding
            {
                fs.write_comment(
                    "thermal pixels are temperatures: T [K] = thermal_kelvin_offset + count * \
                     thermal_kelvin_per_count; polarity and range above only set the display",
                    false,
                )?;
                fs.write_str("thermal_encoding", t.encoding.as_str())?;
                fs.write_f64("thermal_kelvin_per_count", kelvin_per_count)?;
                fs.write_f64("thermal_kelvin_offset", kelvin_offset)?;
            }
        }
        Ok(fs.release_and_get_string()?)
    }

    /// Write the calibration file atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic(path, self.to_yaml()?.as_bytes())
    }

    /// The rig of the paper: Kinect V2 + FLIR T1040, black-hot 20–45 °C.
    pub fn paper() -> Rig {
        let rot = |r: [[f64; 3]; 3]| {
            let m = Matrix3::from_fn(|i, j| r[i][j]);
            // The printed matrices are within 1e-3 of a rotation; projection cannot fail.
            UnitQuaternion::from_matrix(&m)
        };
        let pose = |r, t: [f64; 3]| {
            Pose::from_parts(Translation3::from(Vector3::from(t) / 1000.0), rot(r))
        };
        Rig {
            depth: PinholeCamera::new(
                512,
                424,
                [369.9308, 369.9018, 252.9202, 200.1057],
                Distortion::from_array([-0.0619, 1.1407, 0.0, 0.0, 0.0]),
            ),
            depth_factor: 1000.0,
            rgb: PinholeCamera::new(
                1920,
                1080,
                [1047.2322, 1048.0597, 951.5204, 541.5447],
                Distortion::from_array([0.0135, 0.8399, 0.0, 0.0, 0.0]),
            ),
            rgb_from_depth: pose(
                [
                    [1.000070, -0.001038, -0.004254],
                    [0.000959, 0.999334, -0.036710],
                    [0.004182, 0.036583, 0.999320],
                ],
                [-52.705098, 6.049173, -23.092634],
            ),
            thermal: Some(ThermalCamera {
                camera: PinholeCamera::new(
                    1024,
                    768,
                    [2205.4831, 2208.4475, 483.3466, 350.0717],
                    Distortion::from_array([-0.2537, 0.6770, 0.0, 0.0, 0.0]),
                ),
                thermal_from_depth: pose(
                    [
                        [1.000034, -0.006201, 0.006771],
                        [0.006207, 0.999987, 0.007662],
                        [-0.006879, -0.007658, 0.999939],
                    ],
                    [102.255793, -122.786627, 17.521777],
                ),
                polarity: ThermalPolarity::BlackHot,
                temp_min: 20.0,
                temp_max: 45.0,
                encoding: ThermalEncoding::Agc8,
            }),
        }
    }
}

fn write_camera(fs: &mut FileStorage, prefix: &str, cam: &PinholeCamera) -> Result<()> {
    fs.write_i32(&format!("{prefix}_width"), cam.width as i32)?;
    fs.write_i32(&format!("{prefix}_height"), cam.height as i32)?;
    fs.write_mat(&format!("{prefix}_K"), &cam.k_mat()?)?;
    fs.write_mat(&format!("{prefix}_distortion"), &cam.distortion_mat()?)?;
    Ok(())
}

fn write_extrinsics(fs: &mut FileStorage, r_key: &str, t_key: &str, pose: &Pose) -> Result<()> {
    let r = pose.rotation.to_rotation_matrix().into_inner();
    let rows: Vec<[f64; 3]> = (0..3).map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]).collect();
    fs.write_mat(r_key, &Mat::from_slice_2d(&rows)?)?;
    let t = pose.translation.vector;
    let column: Vec<[f64; 1]> = vec![[t.x], [t.y], [t.z]];
    fs.write_mat(t_key, &Mat::from_slice_2d(&column)?)?;
    Ok(())
}

/// The conventional calibration file of a sequence folder.
pub fn calibration_path(sequence: &Path) -> PathBuf {
    sequence.join("calibration.yaml")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_read_round_trip() {
        let rig = Rig::paper();
        let yaml = rig.to_yaml().unwrap();
        assert!(yaml.starts_with("%YAML:1.0"), "{yaml}");
        let back = Rig::parse(&yaml, Path::new("mem.yaml")).unwrap();
        assert_eq!(back.depth, rig.depth);
        assert_eq!(back.rgb, rig.rgb);
        let t = back.thermal.unwrap();
        assert_eq!(t.polarity, ThermalPolarity::BlackHot);
        assert!(
            (t.thermal_from_depth.translation.vector
                - rig.thermal.unwrap().thermal_from_depth.translation.vector)
                .norm()
                < 1e-15
        );
        assert!(
            back.rgb_from_depth
                .rotation
                .angle_to(&rig.rgb_from_depth.rotation)
                < 1e-12
        );
        // The paper's baseline: about 58 mm between depth and RGB.
        assert!((rig.rgb_from_depth.translation.vector.norm() - 0.0578).abs() < 0.001);
    }

    #[test]
    fn missing_key_is_named() {
        let yaml = Rig::paper().to_yaml().unwrap();
        let without: String = yaml
            .lines()
            .filter(|l| !l.starts_with("depth_factor"))
            .map(|l| format!("{l}\n"))
            .collect();
        let e = Rig::parse(&without, Path::new("calib.yaml")).unwrap_err();
        assert_eq!(e.to_string(), "calib.yaml: missing key `depth_factor`");
    }

    #[test]
    fn partial_thermal_section_is_an_error_naming_the_key() {
        let yaml = Rig::paper().to_yaml().unwrap();
        let without: String = yaml
            .lines()
            .filter(|l| !l.starts_with("thermal_polarity"))
            .map(|l| format!("{l}\n"))
            .collect();
        let e = Rig::parse(&without, Path::new("c.yaml")).unwrap_err();
        assert_eq!(e.to_string(), "c.yaml: missing key `thermal_polarity`");
    }

    #[test]
    fn rig_without_thermal_round_trips() {
        let mut rig = Rig::paper();
        rig.thermal = None;
        let back = Rig::parse(&rig.to_yaml().unwrap(), Path::new("m")).unwrap();
        assert!(back.thermal.is_none());
    }

    #[test]
    fn garbage_is_an_error_naming_the_file() {
        let e = Rig::parse("this: [is not", Path::new("broken.yaml")).unwrap_err();
        assert!(e.to_string().starts_with("broken.yaml"), "{e}");
        let e = Rig::read(Path::new("/nonexistent/calibration.yaml")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/calibration.yaml"));
    }

    #[test]
    fn non_rotation_is_rejected() {
        let yaml = Rig::paper().to_yaml().unwrap().replacen(
            "R_d_rgb: !!opencv-matrix",
            "R_d_rgb_old: !!opencv-matrix",
            1,
        );
        let e = Rig::parse(&yaml, Path::new("c.yaml")).unwrap_err();
        assert_eq!(e.to_string(), "c.yaml: missing key `R_d_rgb`");
        assert!(nearest_rotation(&(Matrix3::identity() * 2.0)).is_none());
        assert!(nearest_rotation(&Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0))).is_none());
    }

    fn radiometric_yaml() -> String {
        let mut rig = Rig::paper();
        if let Some(t) = rig.thermal.as_mut() {
            t.encoding = ThermalEncoding::Radiometric16 {
                kelvin_per_count: 0.01,
                kelvin_offset: 0.0,
            };
        }
        rig.to_yaml().unwrap()
    }

    fn without(yaml: &str, key: &str) -> String {
        yaml.lines()
            .filter(|l| !l.starts_with(key))
            .map(|l| format!("{l}\n"))
            .collect()
    }

    #[test]
    fn radiometric_encoding_round_trips_and_converts() {
        let yaml = radiometric_yaml();
        assert!(yaml.contains("thermal_encoding: radiometric16"), "{yaml}");
        let t = Rig::parse(&yaml, Path::new("c.yaml"))
            .unwrap()
            .thermal
            .unwrap();
        let e = t.encoding;
        assert!(e.is_radiometric());
        // FLIR TemperatureLinear 0.01 K: 30815 counts = 308.15 K = 35 °C.
        assert!((e.celsius_of_count(30815).unwrap() - 35.0).abs() < 1e-9);
        assert_eq!(e.count_of_celsius(35.0), Some(30815));
        assert_eq!(e.count_of_celsius(-300.0), Some(0));
        assert_eq!(ThermalEncoding::Agc8.celsius_of_count(1), None);
        // 8-bit files do not mention an encoding: their text is what it always was.
        assert!(!Rig::paper().to_yaml().unwrap().contains("thermal_encoding"));
        // The display keys are optional for radiometric cameras.
        let bare = without(
            &without(&without(&yaml, "thermal_polarity"), "thermal_temp_min"),
            "thermal_temp_max",
        );
        let t = Rig::parse(&bare, Path::new("c.yaml"))
            .unwrap()
            .thermal
            .unwrap();
        assert_eq!([t.temp_min, t.temp_max], RADIOMETRIC_DISPLAY_RANGE);
        assert_eq!(t.grey_of(15.0), 255);
        assert_eq!(t.grey_of(40.0), 0);
        // ... but not for 8-bit ones.
        let e = Rig::parse(
            &without(&Rig::paper().to_yaml().unwrap(), "thermal_temp_min"),
            Path::new("c.yaml"),
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "c.yaml: missing key `thermal_temp_min`");
    }

    #[test]
    fn radiometric_without_a_unit_or_with_a_bad_one_is_an_error_naming_the_key() {
        let yaml = radiometric_yaml();
        let e = Rig::parse(
            &without(&yaml, "thermal_kelvin_per_count"),
            Path::new("c.yaml"),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("c.yaml: key `thermal_kelvin_per_count`: missing"),
            "{e}"
        );
        let negative =
            without(&yaml, "thermal_kelvin_per_count") + "thermal_kelvin_per_count: -1.\n";
        let e = Rig::parse(&negative, Path::new("c.yaml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`thermal_kelvin_per_count`: must be a positive"),
            "{e}"
        );
        let e = Rig::parse(
            &yaml.replace("radiometric16", "radiometric14"),
            Path::new("c.yaml"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("`thermal_encoding`: `radiometric14`"), "{e}");
        let e = Rig::parse(&without(&yaml, "thermal_encoding"), Path::new("c.yaml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`thermal_kelvin_per_count`: only applies"),
            "{e}"
        );
    }

    #[test]
    fn temperature_mapping_follows_polarity() {
        let t = Rig::paper().thermal.unwrap();
        assert_eq!(t.temperature_of(0), 45.0);
        assert_eq!(t.temperature_of(255), 20.0);
    }
}
