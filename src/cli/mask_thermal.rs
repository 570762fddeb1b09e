//! `rdhslam mask --thermal-only IMAGES OUT`: person masks of thermal images alone, in the
//! thermal camera's own frame, so a user can check a camera's images and a band before a run.
//!
//! Without depth there is no registration, no growing along depth and no shape check: the
//! mask is the band, opened, with small components dropped and the safety margin (steps 2–5
//! and 8 of the mask). Each image gets an overlay (the thermal image in grey, persons red) and
//! a histogram of its values with the band drawn on it; `histogram.png` sums every image's.

use crate::cli::mask::{band_text, settings, MaskArgs, PolarityArg};
use crate::cli::register::prepare;
use anyhow::{bail, Context, Result};
use plotters::prelude::*;
use rdh_core::atomic::write_atomic;
use rdh_core::calibration::RADIOMETRIC_DISPLAY_RANGE;
use rdh_core::image::{DepthImage, GrayImage, Image, RgbImage};
use rdh_core::sequence::{read_thermal, write_gray_png, write_rgb_png};
use rdh_core::{
    Distortion, PinholeCamera, Pose, RdhFrame, Rig, ThermalCamera, ThermalEncoding, ThermalImage,
    ThermalPolarity,
};
use rdh_mask::{FrameBand, HumanMask, Masker, PERSON};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The depth resolution the default smallest component (60 px) is meant for.
const DEPTH_PIXELS: f64 = 512.0 * 424.0;

/// Image files of a folder (PNG, TIFF), sorted by name.
fn images(folder: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(folder)
        .with_context(|| format!("{}: cannot list the thermal images", folder.display()))?;
    let mut out = Vec::new();
    for e in entries {
        let p = e
            .with_context(|| format!("listing {}", folder.display()))?
            .path();
        let ext = p
            .extension()
            .map(|x| x.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if p.is_file() && matches!(ext.as_str(), "png" | "tif" | "tiff") {
            out.push(p);
        }
    }
    out.sort();
    if out.is_empty() {
        bail!(
            "{}: no thermal images (.png, .tif, .tiff)",
            folder.display()
        );
    }
    Ok(out)
}

/// The thermal camera the images come from: the calibration's, or one made of the flags.
fn camera(args: &MaskArgs) -> Result<ThermalCamera> {
    let polarity = match args.polarity {
        PolarityArg::BlackHot | PolarityArg::Calibration => ThermalPolarity::BlackHot,
        PolarityArg::WhiteHot => ThermalPolarity::WhiteHot,
    };
    if let Some(path) = &args.calibration {
        let rig = Rig::read(path)
            .with_context(|| format!("reading the calibration {}", path.display()))?;
        let Some(mut t) = rig.thermal else {
            bail!("{}: the rig has no thermal camera", path.display());
        };
        if args.polarity != PolarityArg::Calibration {
            t.polarity = polarity;
        }
        if args.kelvin_per_count.is_some() {
            bail!(
                "--kelvin-per-count: the calibration {} already says what a thermal pixel is",
                path.display()
            );
        }
        return Ok(t);
    }
    let encoding = match args.kelvin_per_count {
        Some(k) if k.is_finite() && k > 0.0 && args.kelvin_offset.is_finite() => {
            ThermalEncoding::Radiometric16 {
                kelvin_per_count: k,
                kelvin_offset: args.kelvin_offset,
            }
        }
        Some(k) => bail!("--kelvin-per-count {k}: must be a positive number of kelvin"),
        None => ThermalEncoding::Agc8,
    };
    let [temp_min, temp_max] = match encoding {
        ThermalEncoding::Agc8 => [20.0, 45.0],
        ThermalEncoding::Radiometric16 { .. } => RADIOMETRIC_DISPLAY_RANGE,
    };
    Ok(ThermalCamera {
        // Replaced by the images' size; the mask needs no intrinsics without depth.
        camera: PinholeCamera::new(1, 1, [1.0, 1.0, 0.0, 0.0], Distortion::NONE),
        thermal_from_depth: Pose::identity(),
        polarity,
        temp_min,
        temp_max,
        encoding,
    })
}

/// A rig whose "depth" camera is the thermal camera itself, so masks come out in the thermal
/// frame.
fn thermal_rig(t: &ThermalCamera, (w, h): (usize, usize)) -> Rig {
    let f = w.max(1) as f64;
    let cam = PinholeCamera::new(
        w,
        h,
        [f, f, w as f64 / 2.0, h as f64 / 2.0],
        Distortion::NONE,
    );
    Rig {
        depth: cam,
        depth_factor: 1000.0,
        rgb: cam,
        rgb_from_depth: Pose::identity(),
        thermal: Some(ThermalCamera {
            camera: cam,
            thermal_from_depth: Pose::identity(),
            ..*t
        }),
    }
}

/// One image's values, for the histogram: °C for radiometric images, black-hot grey values
/// for 8-bit ones.
struct Values {
    /// Histogram bin lower edges and counts.
    bins: Vec<(f64, f64)>,
    /// Bin width.
    step: f64,
}

fn histogram(values: impl Iterator<Item = f64>, lo: f64, hi: f64, step: f64) -> Values {
    let n = ((hi - lo) / step).ceil().max(1.0) as usize;
    let mut counts = vec![0f64; n];
    for v in values {
        let k = ((v - lo) / step).floor();
        if k >= 0.0 && (k as usize) < n {
            counts[k as usize] += 1.0;
        }
    }
    Values {
        bins: (0..n).map(|k| (lo + k as f64 * step, counts[k])).collect(),
        step,
    }
}

/// Draw a histogram with the band shaded into a PNG at `path` (atomically).
fn write_histogram(
    path: &Path,
    title: &str,
    x_label: &str,
    values: &Values,
    band: Option<[f64; 2]>,
) -> Result<()> {
    rdhslam::plot::register_font()?;
    let (width, height) = (900u32, 480u32);
    let mut buffer = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (width, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let x0 = values.bins.first().map_or(0.0, |b| b.0);
        let x1 = values.bins.last().map_or(1.0, |b| b.0 + values.step);
        let y1 = values.bins.iter().map(|b| b.1).fold(1.0, f64::max) * 1.05;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, 0.0..y1)?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc("pixels")
            .draw()?;
        if let Some([a, b]) = band {
            let (a, b) = (a.max(x0), b.min(x1));
            if a < b {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a, 0.0), (b, y1)],
                        RGBColor(214, 39, 40).mix(0.18).filled(),
                    )))?
                    .label("person band")
                    .legend(|(x, y)| {
                        Rectangle::new(
                            [(x, y - 5), (x + 20, y + 5)],
                            RGBColor(214, 39, 40).mix(0.4).filled(),
                        )
                    });
            }
        }
        chart.draw_series(values.bins.iter().map(|&(x, c)| {
            Rectangle::new(
                [(x, 0.0), (x + values.step, c)],
                RGBColor(31, 119, 180).filled(),
            )
        }))?;
        if band.is_some() {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()?;
        }
        root.present()?;
    }
    let image = Image::from_vec(width as usize, height as usize, 3, buffer)?;
    write_rgb_png(path, &image).with_context(|| format!("writing plot {}", path.display()))?;
    Ok(())
}

/// The thermal image in grey with the persons tinted red.
fn thermal_overlay(grey: &GrayImage, mask: &HumanMask) -> RgbImage {
    let mut out = RgbImage::new(grey.width, grey.height, 3);
    for (i, (&g, &m)) in grey.data.iter().zip(&mask.mask.data).enumerate() {
        let g = g as f32;
        let c = if m == PERSON {
            [0.5 * g + 127.0, 0.5 * g, 0.5 * g]
        } else {
            [g, g, g]
        };
        for (o, v) in out.data[3 * i..3 * i + 3].iter_mut().zip(c) {
            *o = v.clamp(0.0, 255.0) as u8;
        }
    }
    out
}

/// The band of a frame on the histogram's axis (°C, or black-hot grey for 8-bit images,
/// whatever the polarity: the histogram mirrors white-hot images the same way).
fn band_on_axis(band: &FrameBand) -> Option<[f64; 2]> {
    match *band {
        FrameBand::Celsius { band, .. } => Some(band),
        FrameBand::Grey([a, b]) => Some([a as f64, b as f64 + 1.0]),
        // Hotness h >= low is black-hot grey 255 - h <= 255 - low.
        FrameBand::Auto(Some(low)) => Some([0.0, 256.0 - low as f64]),
        FrameBand::Auto(None) => None,
    }
}

/// Run `rdhslam mask --thermal-only`.
pub fn run(args: &MaskArgs, quiet: bool) -> Result<()> {
    let files = images(&args.sequence)?;
    let cam = camera(args)?;
    let radiometric = cam.encoding.is_radiometric();
    let declared = args.calibration.is_some() || args.kelvin_per_count.is_some();
    let mut s = settings(args)?;
    s.grow = None;
    s.shape_check = None;
    prepare(&args.out, &["mask", "overlay", "histogram"], args.force)?;
    let n = args.frames.unwrap_or(files.len()).min(files.len());
    let mut masker: Option<(Masker, (usize, usize))> = None;
    let mut summary = String::from("# image person_pixels person_share components band\n");
    let mut frames = Vec::new();
    let (lo, hi, step, axis) = if radiometric {
        (10.0, 50.0, 0.25, "temperature [°C]")
    } else {
        (0.0, 256.0, 4.0, "black-hot grey value (hot = dark)")
    };
    let mut total = histogram(std::iter::empty(), lo, hi, step);
    let mut last_band = None;
    for path in &files[..n] {
        let encoding = declared.then_some(cam.encoding);
        let image = read_thermal(path, encoding)?;
        let (w, h) = image.size();
        let rig = thermal_rig(&cam, (w, h));
        if masker.as_ref().is_none_or(|(_, size)| *size != (w, h)) {
            let scaled = rdh_mask::MaskSettings {
                min_area: ((s.min_area as f64) * (w * h) as f64 / DEPTH_PIXELS).round() as usize,
                ..s
            };
            masker = Some((Masker::new(&rig, &scaled)?, (w, h)));
        }
        let Some((m, _)) = masker.as_mut() else {
            bail!("internal: no masker");
        };
        let mut frame = RdhFrame {
            timestamp: 0.0,
            depth: DepthImage::new(w, h, 1),
            rgb: RgbImage::new(w, h, 3),
            rgb_valid: GrayImage::new(w, h, 1),
            thermal: GrayImage::new(w, h, 1),
            thermal_valid: GrayImage::new(w, h, 1),
        };
        frame.thermal_valid.data.fill(255);
        let t = rig.thermal.unwrap_or(cam);
        let (mask, values) = match &image {
            ThermalImage::Counts16(counts) => {
                if !radiometric {
                    bail!(
                        "{}: is a 16-bit (radiometric) thermal image but no unit is given: pass \
                         --calibration (thermal_encoding: radiometric16) or --kelvin-per-count",
                        path.display()
                    );
                }
                let celsius: Vec<f64> = counts
                    .data
                    .iter()
                    .map(|c| cam.encoding.celsius_of_count(*c).unwrap_or(0.0))
                    .collect();
                for (g, c) in frame.thermal.data.iter_mut().zip(&celsius) {
                    *g = t.grey_of(*c);
                }
                let mask = m
                    .compute_radiometric(&frame, counts)
                    .with_context(|| format!("masking {}", path.display()))?;
                (mask, histogram(celsius.into_iter(), lo, hi, step))
            }
            ThermalImage::Grey8(grey) => {
                frame.thermal.data.copy_from_slice(&grey.data);
                let mask = m
                    .compute(&frame)
                    .with_context(|| format!("masking {}", path.display()))?;
                let black_hot = grey.data.iter().map(|&g| match t.polarity {
                    ThermalPolarity::BlackHot => g as f64,
                    ThermalPolarity::WhiteHot => 255.0 - g as f64,
                });
                (mask, histogram(black_hot, lo, hi, step))
            }
        };
        for (a, b) in total.bins.iter_mut().zip(&values.bins) {
            a.1 += b.1;
        }
        let stem = path
            .file_stem()
            .map(|x| x.to_string_lossy().into_owned())
            .unwrap_or_else(|| "image".into());
        let name = format!("{stem}.png");
        write_gray_png(&args.out.join("mask").join(&name), &mask.mask)?;
        write_rgb_png(
            &args.out.join("overlay").join(&name),
            &thermal_overlay(&frame.thermal, &mask),
        )?;
        let band = band_on_axis(&mask.band);
        write_histogram(
            &args.out.join("histogram").join(&name),
            &format!("{stem}: {}", band_text(&mask.band)),
            axis,
            &values,
            band,
        )?;
        last_band = band.or(last_band);
        let share = mask.person_pixels as f64 / (w * h).max(1) as f64;
        let _ = writeln!(
            summary,
            "{} {} {:.4} {} {}",
            path.display(),
            mask.person_pixels,
            share,
            mask.components.len(),
            band_text(&mask.band)
        );
        frames.push(serde_json::json!({
            "image": path,
            "person_pixels": mask.person_pixels,
            "person_share": share,
            "components": mask.components.len(),
            "band": band_text(&mask.band),
        }));
    }
    write_histogram(
        &args.out.join("histogram.png"),
        &format!("{n} thermal images"),
        axis,
        &total,
        last_band,
    )?;
    write_atomic(&args.out.join("summary.txt"), summary.as_bytes())?;
    let json = serde_json::json!({
        "images": args.sequence,
        "encoding": cam.encoding.as_str(),
        "settings": format!("{s:?}"),
        "frames": frames,
    });
    write_atomic(
        &args.out.join("mask.json"),
        (serde_json::to_string_pretty(&json)? + "\n").as_bytes(),
    )?;
    if !quiet {
        println!(
            "masked {n} thermal images into {} (mask/, overlay/, histogram/, histogram.png)",
            args.out.display()
        );
    }
    Ok(())
}
