//! Images compressed as a viewer needs them: a recording of raw frames would take about 2 MB a
//! frame (1 MB after Rerun's own compression), so colour and thermal go as JPEG and depth as a
//! 16-bit millimetre PNG (the precision of the depth PNGs the sequences are read from).

use anyhow::{Context, Result};
use image::codecs::jpeg::JpegEncoder;
use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder};

/// JPEG quality of the colour and thermal images.
const QUALITY: u8 = 90;

/// An 8-bit RGB or grey image (by `channels`) as JPEG.
pub fn jpeg(pixels: &[u8], [width, height]: [u32; 2], channels: usize) -> Result<Vec<u8>> {
    let colour = match channels {
        1 => ExtendedColorType::L8,
        3 => ExtendedColorType::Rgb8,
        _ => anyhow::bail!("internal: a JPEG of {channels} channels"),
    };
    let mut out = Vec::new();
    JpegEncoder::new_with_quality(&mut out, QUALITY)
        .encode(pixels, width, height, colour)
        .context("encoding a JPEG for the recording")?;
    Ok(out)
}

/// Depth in metres as a 16-bit PNG in millimetres (0 = none; beyond 65.535 m saturates).
pub fn depth_png(metres: &[f32], [width, height]: [u32; 2]) -> Result<Vec<u8>> {
    let bytes: Vec<u8> = metres
        .iter()
        .flat_map(|&m| {
            let mm = if m.is_finite() && m > 0.0 {
                (m * 1000.0).round().min(f32::from(u16::MAX)) as u16
            } else {
                0
            };
            mm.to_ne_bytes()
        })
        .collect();
    let mut out = Vec::new();
    PngEncoder::new(&mut out)
        .write_image(&bytes, width, height, ExtendedColorType::L16)
        .context("encoding a depth PNG for the recording")?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn depth_png_holds_millimetres() {
        let png = depth_png(&[0.0, 1.2344, 70.0, f32::NAN], [2, 2]).unwrap();
        let decoded = image::load_from_memory(&png).unwrap().into_luma16();
        assert_eq!(decoded.into_raw(), vec![0, 1234, u16::MAX, 0]);
    }

    #[test]
    fn jpeg_decodes_to_its_size() {
        let grey = vec![128u8; 16 * 8];
        let decoded = image::load_from_memory(&jpeg(&grey, [16, 8], 1).unwrap()).unwrap();
        assert_eq!((decoded.width(), decoded.height()), (16, 8));
    }
}
