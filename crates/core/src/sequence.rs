//! The sequence folder reader.
//!
//! A sequence folder holds `rgb/`, `depth/`, `thermal/` images, the TUM-style lists `rgb.txt`,
//! `depth.txt` and optionally `thermal.txt` (`timestamp path` lines, `#` comments, paths relative
//! to the folder), `calibration.yaml` (the rig, optional for plain RGB-D sets) and optionally
//! `groundtruth.txt` (TUM). The depth stream is the reference: each depth image is paired with
//! the nearest colour (and thermal) image within a maximum time difference, each image used at
//! most once (the pairing of the TUM benchmark's `associate.py`). Depth frames without a partner
//! are dropped and counted. [`Sequence::open_associated`] takes the colour-depth pairs from an
//! `associate.py` output file instead, as ORB-SLAM2's RGB-D examples do for TUM RGB-D folders.
//!
//! Images: depth is a 16-bit grey PNG in `depth_factor` units (0 = no measurement; 65535, which
//! 7-Scenes uses for "no measurement", is read as 0); colour any 8-bit PNG/JPEG (converted to RGB);
//! thermal an 8-bit grey PNG, or a 16-bit grey PNG or TIFF of radiometric counts when the
//! calibration says `thermal_encoding: radiometric16` (a 16-bit image under an 8-bit
//! calibration, or the other way round, is an error naming the image).

use crate::calibration::{Rig, ThermalEncoding};
use crate::error::{CoreError, Result};
use crate::frame::{RawFrame, ThermalImage};
use crate::image::{DepthMmImage, GrayImage, Image, RgbImage};
use crate::text_lines::{data_lines, parse_error};
use std::path::{Path, PathBuf};

/// Options for opening a sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequenceOptions {
    /// Largest accepted time difference between associated images, seconds (default 20 ms).
    pub max_time_diff: f64,
    /// Fail when the folder has no thermal stream.
    pub require_thermal: bool,
}

impl Default for SequenceOptions {
    fn default() -> Self {
        SequenceOptions {
            max_time_diff: 0.02,
            require_thermal: false,
        }
    }
}

/// One line of an image list.
#[derive(Debug, Clone, PartialEq)]
pub struct ListEntry {
    /// Seconds.
    pub timestamp: f64,
    /// Absolute path of the image.
    pub path: PathBuf,
}

/// The files of one associated frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameFiles {
    /// The depth image's timestamp.
    pub timestamp: f64,
    /// Depth image.
    pub depth: PathBuf,
    /// Colour image.
    pub rgb: PathBuf,
    /// Thermal image, if the sequence has a thermal stream.
    pub thermal: Option<PathBuf>,
}

/// An opened sequence folder.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// The folder.
    pub root: PathBuf,
    /// The rig, when the folder has `calibration.yaml`.
    pub rig: Option<Rig>,
    /// Associated frames in time order.
    pub frames: Vec<FrameFiles>,
    /// Depth images left out for lack of a colour (or thermal) partner.
    pub dropped: usize,
    /// `groundtruth.txt`, when present.
    pub groundtruth: Option<PathBuf>,
}

/// Read a TUM-style image list (`timestamp path`); paths are resolved against `root`.
pub fn read_list(path: &Path, root: &Path) -> Result<Vec<ListEntry>> {
    let text = std::fs::read_to_string(path).map_err(|e| CoreError::io(path, e))?;
    let mut entries = Vec::new();
    for (number, line) in data_lines(&text) {
        let bad = |message: String| parse_error(path, number, message);
        let mut fields = line.split_whitespace();
        let (Some(stamp), Some(file), None) = (fields.next(), fields.next(), fields.next()) else {
            return Err(bad("expected `timestamp path`".into()));
        };
        let timestamp: f64 = stamp
            .parse()
            .ok()
            .filter(|t: &f64| t.is_finite())
            .ok_or_else(|| bad(format!("`{stamp}` is not a timestamp")))?;
        entries.push(ListEntry {
            timestamp,
            path: root.join(file),
        });
    }
    entries.sort_by(|a, b| a.timestamp.total_cmp(&b.timestamp));
    Ok(entries)
}

/// Pair each stamp of `a` with a stamp of `b` within `max_diff`, closest pairs first, each
/// stamp used at most once. Both slices must be sorted. Returns index pairs sorted by `a`.
pub fn associate_unique(a: &[f64], b: &[f64], max_diff: f64) -> Vec<(usize, usize)> {
    let mut candidates = Vec::new();
    for (i, &t) in a.iter().enumerate() {
        let start = b.partition_point(|&s| s < t - max_diff);
        for (j, &s) in b.iter().enumerate().skip(start) {
            if s > t + max_diff {
                break;
            }
            candidates.push(((t - s).abs(), i, j));
        }
    }
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let (mut used_a, mut used_b) = (vec![false; a.len()], vec![false; b.len()]);
    let mut pairs = Vec::new();
    for (_, i, j) in candidates {
        if !used_a[i] && !used_b[j] {
            used_a[i] = true;
            used_b[j] = true;
            pairs.push((i, j));
        }
    }
    pairs.sort_unstable();
    pairs
}

/// Read an association file as the TUM benchmark's `associate.py rgb.txt depth.txt` writes it:
/// `t_rgb rgb/x.png t_depth depth/y.png` per line (`#` comments), paths relative to `root`.
/// Returns (colour, depth) entries sorted by the depth time.
pub fn read_associations(path: &Path, root: &Path) -> Result<Vec<(ListEntry, ListEntry)>> {
    let text = std::fs::read_to_string(path).map_err(|e| CoreError::io(path, e))?;
    let mut pairs = Vec::new();
    for (number, line) in data_lines(&text) {
        let bad = |message: String| parse_error(path, number, message);
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.len() != 4 {
            return Err(bad(format!(
                "expected `t_rgb rgb_path t_depth depth_path` (associate.py rgb.txt depth.txt), \
                 found {} fields",
                fields.len()
            )));
        }
        let stamp = |s: &str| {
            s.parse::<f64>()
                .ok()
                .filter(|t| t.is_finite())
                .ok_or_else(|| bad(format!("`{s}` is not a timestamp")))
        };
        let top = |p: &str| {
            Path::new(p)
                .components()
                .next()
                .map(|c| c.as_os_str().to_owned())
        };
        if top(fields[1]).as_deref() == Some("depth".as_ref())
            && top(fields[3]).as_deref() == Some("rgb".as_ref())
        {
            return Err(bad(format!(
                "the colour column names `{}` and the depth column `{}`: the columns are \
                 swapped (write the file with `associate.py rgb.txt depth.txt`)",
                fields[1], fields[3]
            )));
        }
        let rgb = ListEntry {
            timestamp: stamp(fields[0])?,
            path: root.join(fields[1]),
        };
        let depth = ListEntry {
            timestamp: stamp(fields[2])?,
            path: root.join(fields[3]),
        };
        pairs.push((rgb, depth));
    }
    pairs.sort_by(|a, b| a.1.timestamp.total_cmp(&b.1.timestamp));
    Ok(pairs)
}

impl Sequence {
    /// Open a sequence folder: read the lists and the rig, associate the streams.
    pub fn open(root: &Path, options: &SequenceOptions) -> Result<Sequence> {
        check_folder(root)?;
        let depth = read_list(&root.join("depth.txt"), root)?;
        let rgb = read_list(&root.join("rgb.txt"), root)?;
        let stamps = |l: &[ListEntry]| l.iter().map(|e| e.timestamp).collect::<Vec<_>>();
        let pairs = associate_unique(&stamps(&depth), &stamps(&rgb), options.max_time_diff);
        let mut rgb_of = vec![None; depth.len()];
        for (d, c) in pairs {
            rgb_of[d] = Some(c);
        }
        let color_depth: Vec<(Option<ListEntry>, ListEntry)> = depth
            .into_iter()
            .zip(rgb_of)
            .map(|(d, c)| (c.map(|c| rgb[c].clone()), d))
            .collect();
        Self::assemble(root, color_depth, options, "colour")
    }

    /// Open a sequence folder whose colour and depth images are paired by an association file
    /// ([`read_associations`]) instead of by `rgb.txt` and `depth.txt`: the pairs are taken as
    /// the file gives them (a TUM RGB-D folder with the file ORB-SLAM2's examples read). A
    /// thermal stream, if the folder has one, is still paired by time. The frame time is the
    /// depth image's, as for [`Sequence::open`].
    pub fn open_associated(
        root: &Path,
        associations: &Path,
        options: &SequenceOptions,
    ) -> Result<Sequence> {
        check_folder(root)?;
        let pairs = read_associations(associations, root)?;
        if pairs.is_empty() {
            return Err(CoreError::Sequence {
                path: associations.to_path_buf(),
                message: "has no `t_rgb rgb_path t_depth depth_path` line".into(),
            });
        }
        let color_depth = pairs.into_iter().map(|(c, d)| (Some(c), d)).collect();
        Self::assemble(root, color_depth, options, "listed colour")
    }

    /// The frames of depth images and their colour partners (`None`: no partner): thermal
    /// paired by time, the rig and ground truth found.
    fn assemble(
        root: &Path,
        color_depth: Vec<(Option<ListEntry>, ListEntry)>,
        options: &SequenceOptions,
        partner: &str,
    ) -> Result<Sequence> {
        let thermal_list = root.join("thermal.txt");
        let thermal = if thermal_list.exists() {
            Some(read_list(&thermal_list, root)?)
        } else if options.require_thermal {
            return Err(CoreError::Sequence {
                path: thermal_list,
                message: "missing: this run needs a thermal stream".into(),
            });
        } else {
            None
        };
        let calibration = crate::calibration::calibration_path(root);
        let rig = if calibration.exists() {
            Some(Rig::read(&calibration)?)
        } else {
            None
        };
        let depth_stamps: Vec<f64> = color_depth.iter().map(|(_, d)| d.timestamp).collect();
        let mut thermal_of = vec![None; color_depth.len()];
        if let Some(t) = &thermal {
            let thermal_stamps: Vec<f64> = t.iter().map(|e| e.timestamp).collect();
            for (d, h) in associate_unique(&depth_stamps, &thermal_stamps, options.max_time_diff) {
                thermal_of[d] = Some(h);
            }
        }
        let total = color_depth.len();
        let mut frames = Vec::new();
        for ((color, depth), thermal_index) in color_depth.into_iter().zip(thermal_of) {
            let Some(color) = color else { continue };
            let thermal_path = match (&thermal, thermal_index) {
                (None, _) => None,
                (Some(t), Some(h)) => Some(t[h].path.clone()),
                (Some(_), None) => continue,
            };
            frames.push(FrameFiles {
                timestamp: depth.timestamp,
                depth: depth.path,
                rgb: color.path,
                thermal: thermal_path,
            });
        }
        if frames.is_empty() {
            return Err(CoreError::Sequence {
                path: root.to_path_buf(),
                message: format!(
                    "no depth image has a {partner}{} partner within {} s",
                    if thermal.is_some() {
                        " and thermal"
                    } else {
                        ""
                    },
                    options.max_time_diff
                ),
            });
        }
        let groundtruth = Some(root.join("groundtruth.txt")).filter(|p| p.exists());
        Ok(Sequence {
            root: root.to_path_buf(),
            rig,
            dropped: total - frames.len(),
            frames,
            groundtruth,
        })
    }

    /// Number of associated frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True when there are no frames (never the case for an opened sequence).
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Load the images of frame `index`.
    pub fn load(&self, index: usize) -> Result<RawFrame> {
        let files = self.frames.get(index).ok_or_else(|| {
            CoreError::Invalid(format!(
                "frame {index} out of range (sequence has {})",
                self.len()
            ))
        })?;
        let depth = read_depth_png(&files.depth)?;
        let rgb = read_rgb(&files.rgb)?;
        let encoding = self
            .rig
            .as_ref()
            .and_then(|r| r.thermal)
            .map(|t| t.encoding);
        let thermal = files
            .thermal
            .as_deref()
            .map(|p| read_thermal(p, encoding))
            .transpose()?;
        if let Some(rig) = &self.rig {
            check_size(
                &files.depth,
                depth.size(),
                (rig.depth.width, rig.depth.height),
            )?;
            check_size(&files.rgb, rgb.size(), (rig.rgb.width, rig.rgb.height))?;
            if let (Some(img), Some(cam), Some(path)) = (&thermal, &rig.thermal, &files.thermal) {
                check_size(path, img.size(), (cam.camera.width, cam.camera.height))?;
            }
        }
        Ok(RawFrame {
            index,
            timestamp: files.timestamp,
            rgb,
            depth,
            thermal,
        })
    }
}

fn check_folder(root: &Path) -> Result<()> {
    if !root.is_dir() {
        return Err(CoreError::Sequence {
            path: root.to_path_buf(),
            message: "is not a sequence folder (no such directory)".into(),
        });
    }
    Ok(())
}

fn check_size(path: &Path, got: (usize, usize), want: (usize, usize)) -> Result<()> {
    if got != want {
        return Err(CoreError::Image {
            path: path.to_path_buf(),
            message: format!(
                "is {}x{}, the calibration says {}x{}",
                got.0, got.1, want.0, want.1
            ),
        });
    }
    Ok(())
}

fn decode(path: &Path) -> Result<image::DynamicImage> {
    let bytes = std::fs::read(path).map_err(|e| CoreError::io(path, e))?;
    image::load_from_memory(&bytes).map_err(|e| CoreError::Image {
        path: path.to_path_buf(),
        message: format!("cannot decode image: {e}"),
    })
}

fn bits_per_channel(image: &image::DynamicImage) -> u8 {
    let color = image.color();
    8 * color.bytes_per_pixel() / color.channel_count()
}

fn pixel_format(
    path: &Path,
    what: &'static str,
    expected: &'static str,
    image: &image::DynamicImage,
) -> CoreError {
    CoreError::PixelFormat {
        path: path.to_path_buf(),
        what,
        expected,
        found: format!("{:?}", image.color()),
        bits_per_channel: bits_per_channel(image),
    }
}

/// Read a 16-bit depth PNG; 65535 is read as 0 (no measurement).
pub fn read_depth_png(path: &Path) -> Result<DepthMmImage> {
    match decode(path)? {
        image::DynamicImage::ImageLuma16(img) => {
            let (w, h) = img.dimensions();
            let data = img
                .into_raw()
                .into_iter()
                .map(|d| if d == u16::MAX { 0 } else { d })
                .collect();
            Image::from_vec(w as usize, h as usize, 1, data)
        }
        other => Err(pixel_format(path, "depth", "a 16-bit grey PNG", &other)),
    }
}

/// Read a colour image as 8-bit RGB.
pub fn read_rgb(path: &Path) -> Result<RgbImage> {
    let img = decode(path)?;
    if bits_per_channel(&img) != 8 {
        return Err(pixel_format(path, "colour", "8 bits per channel", &img));
    }
    let rgb = img.into_rgb8();
    let (w, h) = rgb.dimensions();
    Image::from_vec(w as usize, h as usize, 3, rgb.into_raw())
}

/// Read a thermal image: 8-bit grey, or 16-bit grey (PNG or TIFF) of radiometric counts.
/// With `encoding` (the calibration's), the image's bit depth must be the declared one.
pub fn read_thermal(path: &Path, encoding: Option<ThermalEncoding>) -> Result<ThermalImage> {
    let image = match decode(path)? {
        image::DynamicImage::ImageLuma8(img) => {
            let (w, h) = img.dimensions();
            ThermalImage::Grey8(Image::from_vec(w as usize, h as usize, 1, img.into_raw())?)
        }
        image::DynamicImage::ImageLuma16(img) => {
            let (w, h) = img.dimensions();
            ThermalImage::Counts16(Image::from_vec(w as usize, h as usize, 1, img.into_raw())?)
        }
        other => {
            return Err(pixel_format(
                path,
                "a thermal image",
                "8-bit grey (video) or 16-bit grey (radiometric)",
                &other,
            ))
        }
    };
    match (encoding, &image) {
        (Some(ThermalEncoding::Agc8), ThermalImage::Counts16(_)) => Err(CoreError::Image {
            path: path.to_path_buf(),
            message: "is a 16-bit (radiometric) thermal image, but the calibration gives no unit \
                      for its counts: set `thermal_encoding: radiometric16` and \
                      `thermal_kelvin_per_count` (FLIR TemperatureLinear: 0.01 or 0.1)"
                .into(),
        }),
        (Some(ThermalEncoding::Radiometric16 { .. }), ThermalImage::Grey8(_)) => {
            Err(CoreError::Image {
                path: path.to_path_buf(),
                message: "is an 8-bit thermal image, but the calibration declares \
                          `thermal_encoding: radiometric16` (16-bit counts): set the camera to \
                          radiometric output or the calibration to `agc8`"
                    .into(),
            })
        }
        _ => Ok(image),
    }
}

/// Write a 16-bit grey PNG atomically (radiometric thermal counts).
pub fn write_gray16_png(path: &Path, image: &Image<u16>) -> Result<()> {
    let bytes: Vec<u8> = image.data.iter().flat_map(|d| d.to_ne_bytes()).collect();
    write_png(path, image, image::ExtendedColorType::L16, &bytes)
}

/// Read an 8-bit grey PNG (thermal images, masks).
pub fn read_gray_png(path: &Path) -> Result<GrayImage> {
    match decode(path)? {
        image::DynamicImage::ImageLuma8(img) => {
            let (w, h) = img.dimensions();
            Image::from_vec(w as usize, h as usize, 1, img.into_raw())
        }
        other => Err(pixel_format(path, "the image", "an 8-bit grey PNG", &other)),
    }
}

/// Write an 8-bit grey PNG atomically.
pub fn write_gray_png(path: &Path, image: &GrayImage) -> Result<()> {
    write_png(path, image, image::ExtendedColorType::L8, &image.data)
}

/// Write an 8-bit RGB PNG atomically.
pub fn write_rgb_png(path: &Path, image: &RgbImage) -> Result<()> {
    write_png(path, image, image::ExtendedColorType::Rgb8, &image.data)
}

/// Write a 16-bit depth PNG atomically.
pub fn write_depth_png(path: &Path, image: &DepthMmImage) -> Result<()> {
    // The image crate takes 16-bit samples in native byte order and swaps them for PNG.
    let bytes: Vec<u8> = image.data.iter().flat_map(|d| d.to_ne_bytes()).collect();
    write_png(path, image, image::ExtendedColorType::L16, &bytes)
}

fn write_png<T>(
    path: &Path,
    image: &Image<T>,
    color: image::ExtendedColorType,
    bytes: &[u8],
) -> Result<()> {
    use image::ImageEncoder;
    let mut encoded = Vec::new();
    image::codecs::png::PngEncoder::new(&mut encoded)
        .write_image(bytes, image.width as u32, image.height as u32, color)
        .map_err(|e| CoreError::Image {
            path: path.to_path_buf(),
            message: format!("cannot encode PNG: {e}"),
        })?;
    crate::atomic::write_atomic(path, &encoded)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn association_is_unique_and_within_limit() {
        let depth = [0.0, 0.033, 0.066, 0.1, 0.2];
        let rgb = [0.001, 0.030, 0.031, 0.099, 0.25];
        let pairs = associate_unique(&depth, &rgb, 0.02);
        assert_eq!(pairs, vec![(0, 0), (1, 2), (3, 3)]);
    }

    fn write_list(dir: &Path, name: &str, lines: &[(f64, &str)]) {
        let text: String = lines.iter().map(|(t, p)| format!("{t} {p}\n")).collect();
        std::fs::write(dir.join(name), format!("# test list\n{text}")).unwrap();
    }

    fn tiny_sequence() -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        for sub in ["rgb", "depth", "thermal"] {
            std::fs::create_dir(root.join(sub)).unwrap();
        }
        let mut depth = DepthMmImage::new(4, 3, 1);
        depth.data[5] = 1234;
        depth.data[6] = u16::MAX;
        write_depth_png(&root.join("depth/0.png"), &depth).unwrap();
        write_depth_png(&root.join("depth/1.png"), &depth).unwrap();
        write_rgb_png(&root.join("rgb/0.png"), &RgbImage::new(4, 3, 3)).unwrap();
        write_rgb_png(&root.join("rgb/1.png"), &RgbImage::new(4, 3, 3)).unwrap();
        write_gray_png(&root.join("thermal/0.png"), &GrayImage::new(4, 3, 1)).unwrap();
        write_list(
            root,
            "depth.txt",
            &[(1.0, "depth/0.png"), (2.0, "depth/1.png")],
        );
        write_list(
            root,
            "rgb.txt",
            &[(1.005, "rgb/0.png"), (2.01, "rgb/1.png")],
        );
        write_list(root, "thermal.txt", &[(0.999, "thermal/0.png")]);
        dir
    }

    #[test]
    fn opens_associates_and_loads() {
        let dir = tiny_sequence();
        let seq = Sequence::open(dir.path(), &SequenceOptions::default()).unwrap();
        // The second depth frame has no thermal partner.
        assert_eq!((seq.len(), seq.dropped), (1, 1));
        let frame = seq.load(0).unwrap();
        assert_eq!(frame.depth.data[5], 1234);
        assert_eq!(frame.depth.data[6], 0, "65535 means no measurement");
        assert!(frame.thermal.is_some());
        assert!(seq.load(3).is_err());
    }

    #[test]
    fn association_file_pairs_as_written() {
        let dir = tiny_sequence();
        std::fs::remove_file(dir.path().join("thermal.txt")).unwrap();
        let list = dir.path().join("associations.txt");
        // The second line pairs images 40 ms apart, beyond the 20 ms of time pairing: the
        // file's pairs are taken as given. Lines out of depth order are sorted.
        std::fs::write(
            &list,
            "# associate.py rgb.txt depth.txt\n2.04 rgb/1.png 2.0 depth/1.png\n\
             1.005 rgb/0.png 1.0 depth/0.png\n",
        )
        .unwrap();
        let seq =
            Sequence::open_associated(dir.path(), &list, &SequenceOptions::default()).unwrap();
        assert_eq!((seq.len(), seq.dropped), (2, 0));
        assert_eq!(
            seq.frames[0].timestamp, 1.0,
            "the frame time is the depth time"
        );
        assert_eq!(seq.frames[1].rgb, dir.path().join("rgb/1.png"));
        assert_eq!(seq.frames[1].depth, dir.path().join("depth/1.png"));
        assert_eq!(seq.load(0).unwrap().depth.data[5], 1234);
    }

    #[test]
    fn bad_association_lines_are_named() {
        let dir = tiny_sequence();
        let list = dir.path().join("a.txt");
        let open = |text: &str| {
            std::fs::write(&list, text).unwrap();
            Sequence::open_associated(dir.path(), &list, &SequenceOptions::default())
                .unwrap_err()
                .to_string()
        };
        let name = list.display().to_string();
        let e = open("1.0 rgb/0.png\n");
        assert_eq!(
            e,
            format!(
                "{name}:1: expected `t_rgb rgb_path t_depth depth_path` (associate.py rgb.txt \
                 depth.txt), found 2 fields"
            )
        );
        let e = open("#\n1.0 rgb/0.png x depth/0.png\n");
        assert_eq!(e, format!("{name}:2: `x` is not a timestamp"));
        let e = open("1.0 depth/0.png 1.0 rgb/0.png\n");
        assert!(
            e.starts_with(&format!("{name}:1:")) && e.contains("swapped"),
            "{e}"
        );
        let e = open("# nothing\n");
        assert!(e.starts_with(&name) && e.contains("no `t_rgb"), "{e}");
        let missing = dir.path().join("none.txt");
        let e = Sequence::open_associated(dir.path(), &missing, &SequenceOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.starts_with(&missing.display().to_string()), "{e}");
    }

    #[test]
    fn corrupt_and_missing_images_are_named() {
        let dir = tiny_sequence();
        std::fs::write(dir.path().join("rgb/0.png"), b"\x89PNG garbage").unwrap();
        let seq = Sequence::open(dir.path(), &SequenceOptions::default()).unwrap();
        let e = seq.load(0).unwrap_err().to_string();
        assert!(
            e.contains("rgb/0.png") && e.contains("cannot decode"),
            "{e}"
        );
        std::fs::remove_file(dir.path().join("depth/0.png")).unwrap();
        let e = seq.load(0).unwrap_err().to_string();
        assert!(e.contains("depth/0.png"), "{e}");
    }

    #[test]
    fn eight_bit_depth_is_rejected() {
        let dir = tiny_sequence();
        write_gray_png(&dir.path().join("depth/0.png"), &GrayImage::new(4, 3, 1)).unwrap();
        let e = read_depth_png(&dir.path().join("depth/0.png"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("16-bit"), "{e}");
    }

    #[test]
    fn a_wrong_pixel_format_is_its_own_error_with_the_bit_depth() {
        let dir = tempfile::tempdir().unwrap();
        // Written by the image crate itself, not by this module's writers.
        let rgb16 = dir.path().join("rgb16.png");
        image::ImageBuffer::<image::Rgb<u16>, _>::from_raw(2, 1, vec![1u16, 2, 3, 4, 5, 6])
            .unwrap()
            .save(&rgb16)
            .unwrap();
        let depth8 = dir.path().join("depth8.png");
        image::GrayImage::from_raw(2, 1, vec![7u8, 8])
            .unwrap()
            .save(&depth8)
            .unwrap();
        let cases = [
            (read_rgb(&rgb16).map(|_| ()).unwrap_err(), "colour", 16),
            (read_depth_png(&depth8).map(|_| ()).unwrap_err(), "depth", 8),
            (
                read_gray_png(&rgb16).map(|_| ()).unwrap_err(),
                "the image",
                16,
            ),
            (
                read_thermal(&rgb16, None).map(|_| ()).unwrap_err(),
                "a thermal image",
                16,
            ),
        ];
        for (e, role, bits) in cases {
            let text = e.to_string();
            match e {
                CoreError::PixelFormat {
                    path,
                    what,
                    bits_per_channel,
                    ..
                } => {
                    assert_eq!((what, bits_per_channel), (role, bits), "{text}");
                    assert!(path.ends_with("rgb16.png") || path.ends_with("depth8.png"));
                    assert!(text.contains(&path.display().to_string()), "{text}");
                }
                other => panic!("expected a pixel-format error, got {other}"),
            }
        }
    }

    #[test]
    fn thermal_bit_depth_must_match_the_calibration() {
        let dir = tempfile::tempdir().unwrap();
        let counts = Image::from_vec(3, 2, 1, vec![29315u16, 30815, 0, 1, 65535, 31000]).unwrap();
        let png = dir.path().join("t16.png");
        write_gray16_png(&png, &counts).unwrap();
        let radiometric = ThermalEncoding::Radiometric16 {
            kelvin_per_count: 0.01,
            kelvin_offset: 0.0,
        };
        assert_eq!(
            read_thermal(&png, Some(radiometric)).unwrap(),
            ThermalImage::Counts16(counts.clone())
        );
        let e = read_thermal(&png, Some(ThermalEncoding::Agc8))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with(&png.display().to_string()), "{e}");
        assert!(
            e.contains("gives no unit") && e.contains("thermal_kelvin_per_count"),
            "{e}"
        );
        let grey = dir.path().join("t8.png");
        write_gray_png(&grey, &GrayImage::new(3, 2, 1)).unwrap();
        let e = read_thermal(&grey, Some(radiometric))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with(&grey.display().to_string()), "{e}");
        assert!(e.contains("8-bit") && e.contains("radiometric16"), "{e}");
        assert!(matches!(
            read_thermal(&grey, None).unwrap(),
            ThermalImage::Grey8(_)
        ));
        // 16-bit TIFF, as FLIR's tools export radiometric frames.
        let tiff = dir.path().join("t16.tiff");
        let buffer =
            image::ImageBuffer::<image::Luma<u16>, _>::from_raw(3, 2, counts.data.clone()).unwrap();
        buffer.save(&tiff).unwrap();
        assert_eq!(
            read_thermal(&tiff, Some(radiometric)).unwrap(),
            ThermalImage::Counts16(counts)
        );
    }

    #[test]
    fn bad_list_line_is_named() {
        let dir = tiny_sequence();
        std::fs::write(
            dir.path().join("rgb.txt"),
            "1.0 rgb/0.png\nnot-a-time rgb/1.png\n",
        )
        .unwrap();
        let e = Sequence::open(dir.path(), &SequenceOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.ends_with("rgb.txt:2: `not-a-time` is not a timestamp"),
            "{e}"
        );
    }

    #[test]
    fn missing_folder_or_list_is_an_error() {
        assert!(Sequence::open(Path::new("/no/such/seq"), &SequenceOptions::default()).is_err());
        let dir = tiny_sequence();
        std::fs::remove_file(dir.path().join("thermal.txt")).unwrap();
        let e = Sequence::open(
            dir.path(),
            &SequenceOptions {
                require_thermal: true,
                ..Default::default()
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("thermal.txt"));
    }

    #[test]
    #[ignore = "needs real data in ../shared/data or $RDH_DATA_DIR"]
    fn reads_the_real_7scenes_sequence() {
        let root = crate::real_data::require_shared_data_dir().join("7scenes-50");
        let seq = Sequence::open(&root, &SequenceOptions::default()).unwrap();
        assert_eq!(seq.len(), 50);
        assert!(seq.groundtruth.is_some());
        let f = seq.load(0).unwrap();
        assert_eq!(
            (f.depth.width, f.depth.height, f.rgb.width),
            (640, 480, 640)
        );
        let valid = f.depth.data.iter().filter(|d| **d > 0).count();
        assert!(valid > 640 * 480 / 2, "only {valid} valid depth pixels");
    }
}
