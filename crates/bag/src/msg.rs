//! The few message types a rig records, decoded from either serialisation: `std_msgs/Header`,
//! `sensor_msgs/Image`, `sensor_msgs/CompressedImage` and `sensor_msgs/CameraInfo`.
//!
//! ROS 2 messages are CDR (aligned fields, either byte order); ROS 1 messages are packed
//! little-endian with `uint32` lengths (a header carries a `seq` field ROS 2 dropped). Both
//! are read here directly, the message definition field by field, with every length checked
//! against the bytes left.
//!
//! Header stamps become seconds through their decimal text (`sec.nnnnnnnnn` parsed as `f64`),
//! so a stamp recorded from a list's `1.033333` comes back as exactly the `f64` that parsing
//! `1.033333` gives.

use crate::reader::Serialization;

/// A header: stamp and frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Header {
    /// Seconds part of the stamp.
    pub sec: i64,
    /// Nanoseconds part of the stamp.
    pub nanosec: u32,
    /// The sensor's frame id.
    pub frame_id: String,
}

impl Header {
    /// The stamp in seconds (see the module doc for why through decimal text).
    pub fn seconds(&self) -> f64 {
        stamp_seconds(self.sec, self.nanosec)
    }
}

/// Seconds of a `sec, nanosec` stamp, via its decimal text.
pub fn stamp_seconds(sec: i64, nanosec: u32) -> f64 {
    if sec < 0 {
        // -1 s + 0.25 s is -0.75 s: the decimal text of a negative stamp needs arithmetic.
        return sec as f64 + f64::from(nanosec) * 1e-9;
    }
    format!("{sec}.{nanosec:09}").parse().unwrap_or(sec as f64)
}

/// The decimal text of a stamp, as the sequence lists write it (parses back to
/// [`stamp_seconds`]).
pub fn stamp_text(sec: i64, nanosec: u32) -> String {
    if sec < 0 {
        return format!("{}", stamp_seconds(sec, nanosec));
    }
    let t = format!("{sec}.{nanosec:09}");
    t.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// `sensor_msgs/Image` without its pixels (enough to describe and check a stream).
#[derive(Debug, Clone, PartialEq)]
pub struct ImageMeta {
    /// The header.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`rgb8`, `16UC1`, ...).
    pub encoding: String,
    /// Multi-byte samples are big-endian.
    pub is_bigendian: bool,
    /// Bytes per row.
    pub step: u32,
}

/// `sensor_msgs/Image`.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Everything but the pixels.
    pub meta: ImageMeta,
    /// `step * height` bytes.
    pub data: Vec<u8>,
}

/// `sensor_msgs/CompressedImage`.
#[derive(Debug, Clone, PartialEq)]
pub struct CompressedImage {
    /// The header.
    pub header: Header,
    /// `jpeg`, `png`, or image_transport's longer forms (`bgr8; jpeg compressed bgr8`,
    /// `16UC1; compressedDepth png`).
    pub format: String,
    /// The compressed bytes.
    pub data: Vec<u8>,
}

/// `sensor_msgs/CameraInfo` (the fields a calibration needs).
#[derive(Debug, Clone, PartialEq)]
pub struct CameraInfo {
    /// The header.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial`, ...
    pub distortion_model: String,
    /// Distortion coefficients in the model's order.
    pub d: Vec<f64>,
    /// Intrinsics, row-major 3x3.
    pub k: [f64; 9],
    /// Rectification rotation, row-major 3x3.
    pub r: [f64; 9],
    /// Projection, row-major 3x4.
    pub p: [f64; 12],
}

/// Why a message could not be decoded.
pub type DecodeError = String;

/// The field reads both serialisations provide; the messages are built from them.
trait Fields {
    fn u8(&mut self, what: &str) -> Result<u8, DecodeError>;
    fn u32(&mut self, what: &str) -> Result<u32, DecodeError>;
    fn f64(&mut self, what: &str) -> Result<f64, DecodeError>;
    fn string(&mut self, what: &str) -> Result<String, DecodeError>;
    fn header(&mut self) -> Result<Header, DecodeError>;

    fn image_meta(&mut self) -> Result<ImageMeta, DecodeError> {
        Ok(ImageMeta {
            header: self.header()?,
            height: self.u32("height")?,
            width: self.u32("width")?,
            encoding: self.string("encoding")?,
            is_bigendian: self.u8("is_bigendian")? != 0,
            step: self.u32("step")?,
        })
    }

    fn f64s<const N: usize>(&mut self, what: &str) -> Result<[f64; N], DecodeError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(what)?;
        }
        Ok(out)
    }
}

// ---- ROS 1 ----

struct Ros1<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Ros1<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], DecodeError> {
        let end = self.pos.checked_add(n).filter(|e| *e <= self.data.len());
        let Some(end) = end else {
            return Err(format!(
                "message ends inside `{what}` ({} bytes, needs {} more)",
                self.data.len(),
                self.pos + n - self.data.len()
            ));
        };
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn bytes(&mut self, what: &str) -> Result<&'a [u8], DecodeError> {
        let n = self.u32(what)? as usize;
        self.take(n, what)
    }
}

impl Fields for Ros1<'_> {
    fn u8(&mut self, what: &str) -> Result<u8, DecodeError> {
        Ok(self.take(1, what)?[0])
    }

    fn u32(&mut self, what: &str) -> Result<u32, DecodeError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    fn f64(&mut self, what: &str) -> Result<f64, DecodeError> {
        let b = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(f64::from_le_bytes(a))
    }

    fn string(&mut self, what: &str) -> Result<String, DecodeError> {
        Ok(String::from_utf8_lossy(self.bytes(what)?).into_owned())
    }

    fn header(&mut self) -> Result<Header, DecodeError> {
        let _seq = self.u32("header.seq")?;
        let sec = self.u32("header.stamp.secs")?;
        let nanosec = self.u32("header.stamp.nsecs")?;
        Ok(Header {
            sec: i64::from(sec),
            nanosec,
            frame_id: self.string("header.frame_id")?,
        })
    }
}

// ---- ROS 2 (CDR) ----

/// A CDR (XCDR1) message read field by field. The 4-byte encapsulation header gives the byte
/// order; a primitive is aligned to its size, counted from after that header. Every length is
/// checked against the bytes left before anything is allocated (a generic CDR deserialiser
/// allocates a string's or a sequence's announced length first, so a damaged length of 4 GB
/// in a small message would be allocated and zeroed).
struct Cdr<'a> {
    data: &'a [u8],
    pos: usize,
    little_endian: bool,
}

impl<'a> Cdr<'a> {
    fn new(data: &'a [u8]) -> Result<Cdr<'a>, DecodeError> {
        let Some(h) = data.get(..4) else {
            return Err(format!(
                "not a valid CDR message: {} bytes, shorter than the 4-byte encapsulation header",
                data.len()
            ));
        };
        // CDR_BE 0x0000, CDR_LE 0x0001 and their parameter-list forms 0x0002, 0x0003 (the
        // same layout for these plain structs).
        let little_endian = match (h[0], h[1]) {
            (0, 0) | (0, 2) => false,
            (0, 1) | (0, 3) => true,
            (a, b) => {
                return Err(format!(
                    "not a valid CDR message: unknown encapsulation {a:#04x} {b:#04x}"
                ))
            }
        };
        Ok(Cdr {
            data: &data[4..],
            pos: 0,
            little_endian,
        })
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], DecodeError> {
        let left = self.data.len() - self.pos;
        if n > left {
            return Err(format!(
                "not a valid CDR message: it ends inside `{what}` (needs {n} bytes, {left} left)"
            ));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn align(&mut self, to: usize, what: &str) -> Result<(), DecodeError> {
        let pad = (to - self.pos % to) % to;
        self.take(pad, what).map(|_| ())
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], DecodeError> {
        self.align(N, what)?;
        let mut b = [0u8; N];
        b.copy_from_slice(self.take(N, what)?);
        if !self.little_endian {
            b.reverse();
        }
        Ok(b)
    }

    fn i32(&mut self, what: &str) -> Result<i32, DecodeError> {
        Ok(i32::from_le_bytes(self.array(what)?))
    }

    /// A sequence length whose `item_bytes`-byte items must fit in what is left.
    fn len(&mut self, item_bytes: usize, what: &str) -> Result<usize, DecodeError> {
        let n = self.u32(what)? as usize;
        let left = self.data.len() - self.pos;
        if n > left / item_bytes.max(1) {
            return Err(format!(
                "not a valid CDR message: `{what}` announces {n} items, only {left} bytes left"
            ));
        }
        Ok(n)
    }

    fn bytes(&mut self, what: &str) -> Result<&'a [u8], DecodeError> {
        let n = self.len(1, what)?;
        self.take(n, what)
    }
}

impl Fields for Cdr<'_> {
    fn u8(&mut self, what: &str) -> Result<u8, DecodeError> {
        Ok(self.take(1, what)?[0])
    }

    fn u32(&mut self, what: &str) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }

    fn f64(&mut self, what: &str) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(self.array(what)?))
    }

    /// A string: its length counts the terminating NUL.
    fn string(&mut self, what: &str) -> Result<String, DecodeError> {
        let b = self.bytes(what)?;
        let text = b.strip_suffix(&[0]).unwrap_or(b);
        String::from_utf8(text.to_vec())
            .map_err(|_| format!("not a valid CDR message: `{what}` is not UTF-8"))
    }

    fn header(&mut self) -> Result<Header, DecodeError> {
        let sec = self.i32("header.stamp.sec")?;
        let nanosec = self.u32("header.stamp.nanosec")?;
        Ok(Header {
            sec: i64::from(sec),
            nanosec,
            frame_id: self.string("header.frame_id")?,
        })
    }
}

/// The header of any message that starts with one (all the image and camera messages).
pub fn decode_header(data: &[u8], s: Serialization) -> Result<Header, DecodeError> {
    match s {
        Serialization::Ros1 => Ros1 { data, pos: 0 }.header(),
        Serialization::Cdr => Cdr::new(data)?.header(),
    }
}

/// An image's header and layout, without decoding the pixels (the data may be cut short).
pub fn decode_image_meta(data: &[u8], s: Serialization) -> Result<ImageMeta, DecodeError> {
    match s {
        Serialization::Ros1 => Ros1 { data, pos: 0 }.image_meta(),
        Serialization::Cdr => Cdr::new(data)?.image_meta(),
    }
}

/// A whole `sensor_msgs/Image`.
pub fn decode_image(data: &[u8], s: Serialization) -> Result<Image, DecodeError> {
    match s {
        Serialization::Ros1 => {
            let mut r = Ros1 { data, pos: 0 };
            let meta = r.image_meta()?;
            let pixels = r.bytes("data")?.to_vec();
            Ok(Image { meta, data: pixels })
        }
        Serialization::Cdr => {
            let mut r = Cdr::new(data)?;
            let meta = r.image_meta()?;
            let pixels = r.bytes("data")?.to_vec();
            Ok(Image { meta, data: pixels })
        }
    }
}

/// A compressed image's header and format, without its bytes.
pub fn decode_compressed_meta(
    data: &[u8],
    s: Serialization,
) -> Result<(Header, String), DecodeError> {
    match s {
        Serialization::Ros1 => {
            let mut r = Ros1 { data, pos: 0 };
            Ok((r.header()?, r.string("format")?))
        }
        Serialization::Cdr => {
            let mut r = Cdr::new(data)?;
            Ok((r.header()?, r.string("format")?))
        }
    }
}

/// A whole `sensor_msgs/CompressedImage`; with `partial`, data cut short is accepted (for
/// reading image sizes from the first bytes).
pub fn decode_compressed(
    data: &[u8],
    s: Serialization,
    partial: bool,
) -> Result<CompressedImage, DecodeError> {
    match s {
        Serialization::Ros1 => {
            let mut r = Ros1 { data, pos: 0 };
            let header = r.header()?;
            let format = r.string("format")?;
            let len = r.u32("data")? as usize;
            let available = data.len() - r.pos;
            if len > available && !partial {
                return Err(format!(
                    "message ends inside `data` ({len} bytes announced, {available} present)"
                ));
            }
            let bytes = r.take(len.min(available), "data")?.to_vec();
            Ok(CompressedImage {
                header,
                format,
                data: bytes,
            })
        }
        Serialization::Cdr => {
            let mut r = Cdr::new(data)?;
            let header = r.header()?;
            let format = r.string("format")?;
            let len = r.u32("data")? as usize;
            let available = r.data.len() - r.pos;
            if len > available && !partial {
                return Err(format!(
                    "not a valid CDR message: it ends inside `data` ({len} bytes announced, \
                     {available} present)"
                ));
            }
            let bytes = r.take(len.min(available), "data")?.to_vec();
            Ok(CompressedImage {
                header,
                format,
                data: bytes,
            })
        }
    }
}

/// A `sensor_msgs/CameraInfo`.
pub fn decode_camera_info(data: &[u8], s: Serialization) -> Result<CameraInfo, DecodeError> {
    match s {
        Serialization::Ros1 => {
            let mut r = Ros1 { data, pos: 0 };
            let header = r.header()?;
            let height = r.u32("height")?;
            let width = r.u32("width")?;
            let distortion_model = r.string("distortion_model")?;
            let n = r.u32("D")? as usize;
            if n > 64 {
                return Err(format!("{n} distortion coefficients"));
            }
            let mut d = Vec::with_capacity(n);
            for _ in 0..n {
                d.push(r.f64("D")?);
            }
            Ok(CameraInfo {
                header,
                height,
                width,
                distortion_model,
                d,
                k: r.f64s::<9>("K")?,
                r: r.f64s::<9>("R")?,
                p: r.f64s::<12>("P")?,
            })
        }
        Serialization::Cdr => {
            let mut r = Cdr::new(data)?;
            let header = r.header()?;
            let height = r.u32("height")?;
            let width = r.u32("width")?;
            let distortion_model = r.string("distortion_model")?;
            let n = r.len(8, "d")?;
            let mut d = Vec::with_capacity(n);
            for _ in 0..n {
                d.push(r.f64("d")?);
            }
            Ok(CameraInfo {
                header,
                height,
                width,
                distortion_model,
                d,
                k: r.f64s::<9>("k")?,
                r: r.f64s::<9>("r")?,
                p: r.f64s::<12>("p")?,
            })
        }
    }
}

/// A ROS 1 `sensor_msgs/Image` as a recorder serialises it (seq 7, stamp 3.5 s, frame `cam`),
/// for the unit tests of the decoders.
#[cfg(test)]
pub(crate) fn ros1_image(encoding: &str, w: u32, h: u32, step: u32, pixels: &[u8]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(7u32.to_le_bytes());
    b.extend(3u32.to_le_bytes());
    b.extend(500_000_000u32.to_le_bytes());
    b.extend(3u32.to_le_bytes());
    b.extend(b"cam");
    b.extend(h.to_le_bytes());
    b.extend(w.to_le_bytes());
    b.extend((encoding.len() as u32).to_le_bytes());
    b.extend(encoding.as_bytes());
    b.push(0);
    b.extend(step.to_le_bytes());
    b.extend((pixels.len() as u32).to_le_bytes());
    b.extend(pixels);
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_round_trip_through_their_text() {
        let t = stamp_seconds(1, 33_333_000);
        assert_eq!(t, "1.033333".parse::<f64>().unwrap());
        assert_eq!(stamp_text(1, 33_333_000), "1.033333");
        assert_eq!(stamp_text(12, 0), "12");
        assert_eq!(stamp_text(0, 500_000_000).parse::<f64>().unwrap(), 0.5);
        assert!((stamp_seconds(-1, 250_000_000) + 0.75).abs() < 1e-12);
    }

    #[test]
    fn ros1_image_decodes_and_short_data_is_an_error() {
        let bytes = ros1_image("mono8", 2, 2, 2, &[1, 2, 3, 4]);
        let img = decode_image(&bytes, Serialization::Ros1).unwrap();
        assert_eq!(img.meta.header.seconds(), 3.5);
        assert_eq!(
            (img.meta.width, img.meta.height, img.meta.encoding.as_str()),
            (2, 2, "mono8")
        );
        assert_eq!(img.data, vec![1, 2, 3, 4]);
        let e = decode_image(&bytes[..bytes.len() - 1], Serialization::Ros1).unwrap_err();
        assert!(e.contains("`data`"), "{e}");
        let meta = decode_image_meta(&bytes[..41], Serialization::Ros1).unwrap();
        assert_eq!(meta.step, 2);
    }

    #[test]
    fn cdr_image_decodes() {
        // Encapsulation (CDR little-endian), stamp, frame_id "ab", then the image fields.
        let mut b = vec![0u8, 1, 0, 0];
        b.extend(5i32.to_le_bytes());
        b.extend(250_000_000u32.to_le_bytes());
        b.extend(3u32.to_le_bytes());
        b.extend(b"ab\0");
        b.push(0); // align to 4
        b.extend(1u32.to_le_bytes());
        b.extend(2u32.to_le_bytes());
        b.extend(6u32.to_le_bytes());
        b.extend(b"16UC1\0");
        b.push(0); // is_bigendian
        b.push(0); // align step to 4
        b.extend(4u32.to_le_bytes());
        b.extend(4u32.to_le_bytes());
        b.extend([0xe8, 0x03, 0xd0, 0x07]);
        let img = decode_image(&b, Serialization::Cdr).unwrap();
        assert_eq!(img.meta.header.seconds(), 5.25);
        assert_eq!(img.meta.header.frame_id, "ab");
        assert_eq!((img.meta.width, img.meta.height), (2, 1));
        assert_eq!(img.meta.encoding, "16UC1");
        assert_eq!(img.data, vec![0xe8, 0x03, 0xd0, 0x07]);
        assert!(decode_image(&b[..b.len() - 2], Serialization::Cdr).is_err());
    }
}
