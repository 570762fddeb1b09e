//! Pixels of image messages turned into the core's images.
//!
//! The unit of depth comes from the encoding, never from a user's factor: `16UC1` (and
//! iai_kinect2's 16-bit `compressedDepth` PNG) is millimetres, `32FC1` is metres, and both are
//! converted into the rig's `depth_factor` units per metre (1000 for the usual millimetre
//! files); a depth that does not fit 16 bits, a NaN or a non-positive value is "no
//! measurement" (0), as is 65535 (which some sensors use for it, and the folder reader too).
//! `mono16` depth has no unit and is refused. Colour: `rgb8`, `bgr8`, `rgba8`, `bgra8`, `mono8`
//! and JPEG/PNG. Thermal: `mono8` (AGC video), or `mono16` radiometric counts mapped to grey
//! through the rig's temperature range and polarity (see [`ThermalScale`]).

use crate::msg::{decode_compressed, decode_image, Image};
use crate::reader::TopicInfo;
use rdh_core::image::{DepthMmImage, GrayImage, Image as Image16, RgbImage};
use rdh_core::ThermalImage;
use rdh_core::ThermalPolarity;

/// Why a message could not be turned into an image.
pub type DecodeError = String;

/// The message types an image topic may have.
pub const IMAGE_TYPE: &str = "sensor_msgs/Image";
/// The compressed image type (also iai_kinect2's `compressedDepth`).
pub const COMPRESSED_TYPE: &str = "sensor_msgs/CompressedImage";
/// Camera calibration messages.
pub const CAMERA_INFO_TYPE: &str = "sensor_msgs/CameraInfo";

/// How radiometric thermal counts become the 8-bit grey the mask works on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalScale {
    /// Kelvin per count of a `mono16` image (FLIR TemperatureLinear: 0.01 or 0.1).
    pub kelvin_per_count: f64,
    /// °C of the cold grey end (the rig's `thermal_temp_min`).
    pub temp_min: f64,
    /// °C of the hot grey end.
    pub temp_max: f64,
    /// Which end is hot.
    pub polarity: ThermalPolarity,
}

impl ThermalScale {
    /// Grey value of a radiometric count (inverse of the rig's grey-to-temperature map).
    pub fn grey(&self, count: u16) -> u8 {
        let celsius = f64::from(count) * self.kelvin_per_count - 273.15;
        let hot = ((celsius - self.temp_min) / (self.temp_max - self.temp_min)).clamp(0.0, 1.0);
        let s = match self.polarity {
            ThermalPolarity::BlackHot => 1.0 - hot,
            ThermalPolarity::WhiteHot => hot,
        };
        (s * 255.0).round() as u8
    }
}

fn raw(data: &[u8], topic: &TopicInfo) -> Result<Image, DecodeError> {
    let img = decode_image(data, topic.serialization)?;
    let m = &img.meta;
    let bytes_per_pixel = match m.encoding.as_str() {
        "rgb8" | "bgr8" | "8UC3" => 3,
        "rgba8" | "bgra8" | "8UC4" => 4,
        "mono8" | "8UC1" => 1,
        "mono16" | "16UC1" => 2,
        "32FC1" => 4,
        other => {
            return Err(format!(
                "encoding `{other}` is not supported (rgb8, bgr8, rgba8, bgra8, mono8, mono16, \
                 16UC1, 32FC1)"
            ))
        }
    };
    let row = m.width as usize * bytes_per_pixel;
    if (m.step as usize) < row || img.data.len() < m.step as usize * m.height as usize {
        // In u128: a damaged width and height multiply beyond 64 bits.
        return Err(format!(
            "{}x{} {} needs {} bytes per row and {} bytes, the message has step {} and {} bytes",
            m.width,
            m.height,
            m.encoding,
            row,
            row as u128 * u128::from(m.height),
            m.step,
            img.data.len()
        ));
    }
    Ok(img)
}

/// The rows of an image without their padding.
fn rows(img: &Image, bytes_per_pixel: usize) -> impl Iterator<Item = &[u8]> {
    let (w, step) = (img.meta.width as usize, img.meta.step as usize);
    img.data
        .chunks(step.max(1))
        .take(img.meta.height as usize)
        .map(move |r| &r[..w * bytes_per_pixel])
}

fn decode_file(bytes: &[u8]) -> Result<image::DynamicImage, DecodeError> {
    image::load_from_memory(bytes).map_err(|e| format!("cannot decode the compressed image: {e}"))
}

fn check_type(topic: &TopicInfo) -> Result<bool, DecodeError> {
    match topic.msg_type.as_str() {
        IMAGE_TYPE => Ok(false),
        COMPRESSED_TYPE => Ok(true),
        other => Err(format!(
            "is a {other} topic; an image topic is {IMAGE_TYPE} or {COMPRESSED_TYPE}"
        )),
    }
}

/// A colour message as 8-bit RGB.
pub fn rgb(data: &[u8], topic: &TopicInfo) -> Result<RgbImage, DecodeError> {
    if check_type(topic)? {
        let c = decode_compressed(data, topic.serialization, false)?;
        let img = decode_file(&c.data)?;
        if img.color().bytes_per_pixel() / img.color().channel_count() != 1 {
            return Err(format!(
                "colour must be 8 bits per channel, found {:?}",
                img.color()
            ));
        }
        let rgb = img.into_rgb8();
        let (w, h) = rgb.dimensions();
        return RgbImage::from_vec(w as usize, h as usize, 3, rgb.into_raw())
            .map_err(|e| e.to_string());
    }
    let img = raw(data, topic)?;
    let (w, h) = (img.meta.width as usize, img.meta.height as usize);
    let mut out = Vec::with_capacity(w * h * 3);
    match img.meta.encoding.as_str() {
        "rgb8" => rows(&img, 3).for_each(|r| out.extend_from_slice(r)),
        "bgr8" | "8UC3" => rows(&img, 3).for_each(|r| {
            r.chunks_exact(3)
                .for_each(|p| out.extend_from_slice(&[p[2], p[1], p[0]]))
        }),
        "rgba8" => rows(&img, 4).for_each(|r| {
            r.chunks_exact(4)
                .for_each(|p| out.extend_from_slice(&p[..3]))
        }),
        "bgra8" | "8UC4" => rows(&img, 4).for_each(|r| {
            r.chunks_exact(4)
                .for_each(|p| out.extend_from_slice(&[p[2], p[1], p[0]]))
        }),
        "mono8" | "8UC1" => {
            rows(&img, 1).for_each(|r| r.iter().for_each(|&g| out.extend_from_slice(&[g, g, g])))
        }
        other => {
            return Err(format!(
                "encoding `{other}` is not a colour encoding (rgb8, bgr8, rgba8, bgra8, mono8)"
            ))
        }
    }
    RgbImage::from_vec(w, h, 3, out).map_err(|e| e.to_string())
}

fn u16_sample(p: &[u8], big_endian: bool) -> u16 {
    if big_endian {
        u16::from_be_bytes([p[0], p[1]])
    } else {
        u16::from_le_bytes([p[0], p[1]])
    }
}

/// Millimetres to `factor` units per metre; 0 when it does not fit.
fn mm_to_units(mm: u16, factor: f64) -> u16 {
    if mm == u16::MAX {
        return 0;
    }
    if factor == 1000.0 {
        return mm;
    }
    metres_to_units(f64::from(mm) / 1000.0, factor)
}

fn metres_to_units(m: f64, factor: f64) -> u16 {
    let u = (m * factor).round();
    if u.is_finite() && u > 0.0 && u < f64::from(u16::MAX) {
        u as u16
    } else {
        0
    }
}

/// A depth message in `depth_factor` units per metre.
pub fn depth(
    data: &[u8],
    topic: &TopicInfo,
    depth_factor: f64,
) -> Result<DepthMmImage, DecodeError> {
    if check_type(topic)? {
        let c = decode_compressed(data, topic.serialization, false)?;
        return compressed_depth(&c.format, &c.data, depth_factor);
    }
    let img = raw(data, topic)?;
    let (w, h) = (img.meta.width as usize, img.meta.height as usize);
    let be = img.meta.is_bigendian;
    let mut out = Vec::with_capacity(w * h);
    match img.meta.encoding.as_str() {
        "16UC1" => rows(&img, 2).for_each(|r| {
            r.chunks_exact(2)
                .for_each(|p| out.push(mm_to_units(u16_sample(p, be), depth_factor)))
        }),
        "32FC1" => rows(&img, 4).for_each(|r| {
            r.chunks_exact(4).for_each(|p| {
                let b = [p[0], p[1], p[2], p[3]];
                let m = if be {
                    f32::from_be_bytes(b)
                } else {
                    f32::from_le_bytes(b)
                };
                out.push(metres_to_units(f64::from(m), depth_factor))
            })
        }),
        "mono16" => {
            return Err(
                "depth encoding `mono16` carries no unit: depth must be 16UC1 (millimetres) \
                        or 32FC1 (metres)"
                    .into(),
            )
        }
        other => {
            return Err(format!(
                "encoding `{other}` is not a depth encoding (16UC1 millimetres, 32FC1 metres)"
            ))
        }
    }
    DepthMmImage::from_vec(w, h, 1, out).map_err(|e| e.to_string())
}

const PNG_MAGIC: &[u8] = b"\x89PNG";
/// image_transport's compressedDepth header: format (i32) and two float quantisation
/// parameters, before the PNG.
const DEPTH_HEADER: usize = 12;

/// iai_kinect2 / image_transport `compressedDepth`: a 12-byte header, then a PNG holding
/// either 16-bit millimetres (`16UC1; ...`) or inverse depth quantised with the header's
/// parameters (`32FC1; ...`: depth = a / (q - b) metres).
fn compressed_depth(format: &str, bytes: &[u8], factor: f64) -> Result<DepthMmImage, DecodeError> {
    let source = format.split(';').next().unwrap_or("").trim();
    let (header, png) = if bytes.starts_with(PNG_MAGIC) {
        (None, bytes)
    } else if bytes.len() > DEPTH_HEADER && bytes[DEPTH_HEADER..].starts_with(PNG_MAGIC) {
        (Some(&bytes[..DEPTH_HEADER]), &bytes[DEPTH_HEADER..])
    } else {
        return Err(format!(
            "compressed depth (format `{format}`) is not PNG: only 16UC1 PNG and compressedDepth \
             PNG are supported"
        ));
    };
    let img = decode_file(png)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let samples = match img {
        image::DynamicImage::ImageLuma16(i) => i.into_raw(),
        other => {
            return Err(format!(
                "compressed depth must be a 16-bit grey PNG, found {:?}",
                other.color()
            ))
        }
    };
    let out = if source == "32FC1" {
        let h = header.ok_or("32FC1 compressedDepth without its 12-byte quantisation header")?;
        let a = f32::from_le_bytes([h[4], h[5], h[6], h[7]]);
        let b = f32::from_le_bytes([h[8], h[9], h[10], h[11]]);
        samples
            .iter()
            .map(|&q| {
                if q == 0 {
                    0
                } else {
                    metres_to_units(f64::from(a / (f32::from(q) - b)), factor)
                }
            })
            .collect()
    } else if source.is_empty() || source == "16UC1" {
        samples.iter().map(|&mm| mm_to_units(mm, factor)).collect()
    } else {
        return Err(format!(
            "compressed depth of `{source}` is not supported (16UC1, 32FC1)"
        ));
    };
    DepthMmImage::from_vec(w, h, 1, out).map_err(|e| e.to_string())
}

/// A thermal message as the rig's images are: radiometric counts when the rig is
/// `radiometric16` (`keep_counts`), 8-bit grey otherwise (16-bit counts then mapped onto the
/// rig's grey range by `scale`).
pub fn thermal(
    data: &[u8],
    topic: &TopicInfo,
    scale: Option<&ThermalScale>,
    keep_counts: bool,
) -> Result<ThermalImage, DecodeError> {
    let radiometric = |w: usize, h: usize, counts: Vec<u16>| -> Result<ThermalImage, DecodeError> {
        if keep_counts {
            return Image16::from_vec(w, h, 1, counts)
                .map(ThermalImage::Counts16)
                .map_err(|e| e.to_string());
        }
        let s = scale.ok_or(
            "a mono16 (radiometric) thermal image needs the rig's thermal temperature range",
        )?;
        GrayImage::from_vec(w, h, 1, counts.iter().map(|&c| s.grey(c)).collect())
            .map(ThermalImage::Grey8)
            .map_err(|e| e.to_string())
    };
    let grey = |w: usize, h: usize, values: Vec<u8>| -> Result<ThermalImage, DecodeError> {
        if keep_counts {
            return Err(
                "the calibration declares thermal_encoding: radiometric16, but the \
                        thermal message is 8-bit (mono8): record the camera's 16-bit \
                        TemperatureLinear output, or declare agc8"
                    .to_string(),
            );
        }
        GrayImage::from_vec(w, h, 1, values)
            .map(ThermalImage::Grey8)
            .map_err(|e| e.to_string())
    };
    if check_type(topic)? {
        let c = decode_compressed(data, topic.serialization, false)?;
        let img = decode_file(&c.data)?;
        let (w, h) = (img.width() as usize, img.height() as usize);
        return match img {
            image::DynamicImage::ImageLuma8(i) => grey(w, h, i.into_raw()),
            image::DynamicImage::ImageLuma16(i) => radiometric(w, h, i.into_raw()),
            other => Err(format!(
                "a thermal image must be 8- or 16-bit grey, found {:?}",
                other.color()
            )),
        };
    }
    let img = raw(data, topic)?;
    let (w, h) = (img.meta.width as usize, img.meta.height as usize);
    match img.meta.encoding.as_str() {
        "mono8" | "8UC1" => {
            let mut out = Vec::with_capacity(w * h);
            rows(&img, 1).for_each(|r| out.extend_from_slice(r));
            grey(w, h, out)
        }
        "mono16" | "16UC1" => {
            let be = img.meta.is_bigendian;
            let mut counts = Vec::with_capacity(w * h);
            rows(&img, 2).for_each(|r| {
                r.chunks_exact(2)
                    .for_each(|p| counts.push(u16_sample(p, be)))
            });
            radiometric(w, h, counts)
        }
        other => Err(format!(
            "encoding `{other}` is not a thermal encoding (mono8, mono16)"
        )),
    }
}

/// Width and height of an image message from its first bytes (enough for raw images and for
/// the header of a PNG or JPEG), and its encoding or format.
pub fn size_and_encoding(
    prefix: &[u8],
    topic: &TopicInfo,
) -> Result<(Option<(u32, u32)>, String), DecodeError> {
    match check_type(topic)? {
        false => {
            let m = crate::msg::decode_image_meta(prefix, topic.serialization)?;
            Ok((Some((m.width, m.height)), m.encoding))
        }
        true => {
            let c = decode_compressed(prefix, topic.serialization, true)?;
            let bytes = match c.data.get(DEPTH_HEADER..) {
                Some(rest) if !c.data.starts_with(PNG_MAGIC) && rest.starts_with(PNG_MAGIC) => rest,
                _ => &c.data[..],
            };
            let size = image::ImageReader::new(std::io::Cursor::new(bytes))
                .with_guessed_format()
                .ok()
                .and_then(|r| r.into_dimensions().ok());
            Ok((size, c.format))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::ros1_image;
    use crate::reader::Serialization;

    fn topic(ty: &str) -> TopicInfo {
        TopicInfo {
            name: "/t".into(),
            msg_type: ty.into(),
            serialization: Serialization::Ros1,
        }
    }

    #[test]
    fn depth_unit_comes_from_the_encoding() {
        let t = topic(IMAGE_TYPE);
        let mm = ros1_image("16UC1", 2, 1, 4, &[0xd2, 0x04, 0xff, 0xff]);
        assert_eq!(depth(&mm, &t, 1000.0).unwrap().data, vec![1234, 0]);
        assert_eq!(depth(&mm, &t, 5000.0).unwrap().data, vec![6170, 0]);
        let m: Vec<u8> = [1.234f32, f32::NAN]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let metres = ros1_image("32FC1", 2, 1, 8, &m);
        assert_eq!(depth(&metres, &t, 1000.0).unwrap().data, vec![1234, 0]);
        let e = depth(&ros1_image("mono16", 2, 1, 4, &[0; 4]), &t, 1000.0).unwrap_err();
        assert!(e.contains("no unit"), "{e}");
    }

    #[test]
    fn colour_orders_and_row_padding() {
        let t = topic(IMAGE_TYPE);
        // 1x2 bgr8 with 2 bytes of padding per row.
        let b = ros1_image("bgr8", 1, 2, 5, &[1, 2, 3, 9, 9, 4, 5, 6, 9, 9]);
        assert_eq!(rgb(&b, &t).unwrap().data, vec![3, 2, 1, 6, 5, 4]);
        let e = rgb(&ros1_image("yuv422", 1, 1, 2, &[0, 0]), &t).unwrap_err();
        assert!(e.contains("`yuv422` is not supported"), "{e}");
        let short = ros1_image("rgb8", 2, 2, 6, &[0; 11]);
        assert!(rgb(&short, &t)
            .unwrap_err()
            .contains("needs 6 bytes per row"));
    }

    #[test]
    fn radiometric_counts_follow_the_rig_range() {
        let s = ThermalScale {
            kelvin_per_count: 0.01,
            temp_min: 20.0,
            temp_max: 45.0,
            polarity: ThermalPolarity::BlackHot,
        };
        // 45 °C = 318.15 K = 31815 counts: hottest, black.
        assert_eq!(s.grey(31815), 0);
        assert_eq!(s.grey(29315), 255);
        let mid = s.grey(30565); // 32.5 °C
        assert!((i32::from(mid) - 128).abs() <= 1, "{mid}");
    }
}
