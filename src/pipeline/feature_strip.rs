//! The run's feature strip, `features.png`: a few frames spread over the run, each the grey
//! image the tracker saw with person pixels tinted red, and its features: green the keypoints
//! matched to map points and kept by the pose optimisation, yellow the other static keypoints
//! (unmatched, or rejected as outliers), and red crosses the keypoints ORB finds on people
//! when the mask is switched off, i.e. the ones the thermal mask kept out of tracking.

use crate::slam::{extract_orb, OrbSettings, TrackedKeypoint};
use anyhow::{Context, Result};
use plotters::prelude::*;
use std::path::Path;

const TRACKED: RGBColor = RGBColor(30, 200, 40);
const UNMATCHED: RGBColor = RGBColor(255, 200, 0);
const ON_PEOPLE: RGBColor = RGBColor(240, 30, 30);
/// Height of the caption band above each tile and of the legend below the strip, pixels.
const CAPTION: u32 = 30;
const LEGEND: u32 = 34;

/// One frame of the strip.
#[derive(Clone, Debug)]
pub struct StripTile {
    /// Frame index in the run.
    pub index: usize,
    /// Image size, pixels.
    pub width: usize,
    /// See `width`.
    pub height: usize,
    /// The (undistorted) grey image handed to the tracker.
    pub gray: Vec<u8>,
    /// Per pixel: person (true) in the same image; empty without a person mask.
    pub person: Vec<bool>,
    /// The tracker's keypoints and their use.
    pub keypoints: Vec<TrackedKeypoint>,
    /// Keypoints found without the mask that lie on person pixels, (x, y).
    pub on_people: Vec<(f32, f32)>,
}

/// `n` frame indices spread evenly over `total` frames (the middles of n equal parts).
pub fn strip_frames(total: usize, n: usize) -> Vec<usize> {
    if total == 0 || n == 0 {
        return Vec::new();
    }
    let n = n.min(total);
    (0..n).map(|i| (2 * i + 1) * total / (2 * n)).collect()
}

/// A tile from what the tracker saw. `person` is in the tracker's image (255 = person), or
/// `None`; ORB runs once more without a mask to find the keypoints on people.
pub fn capture_tile(
    index: usize,
    (width, height): (usize, usize),
    gray: &[u8],
    person: Option<&[u8]>,
    keypoints: Vec<TrackedKeypoint>,
    orb: &OrbSettings,
) -> Result<StripTile> {
    let person: Vec<bool> = person
        .map(|p| p.iter().map(|&v| v == rdh_mask::PERSON).collect())
        .unwrap_or_default();
    let mut on_people = Vec::new();
    if person.iter().any(|&p| p) {
        let all = extract_orb(gray, width, height, None, orb)
            .with_context(|| format!("features of frame {index} without the mask"))?;
        for k in &all.keypoints {
            let (x, y) = (k.x.round() as usize, k.y.round() as usize);
            if x < width && y < height && person[y * width + x] {
                on_people.push((k.x, k.y));
            }
        }
    }
    Ok(StripTile {
        index,
        width,
        height,
        gray: gray.to_vec(),
        person,
        keypoints,
        on_people,
    })
}

/// Draw the tiles side by side into a PNG at `path` (written atomically).
pub fn write_strip(path: &Path, tiles: &[StripTile]) -> Result<()> {
    let Some(first) = tiles.first() else {
        return Ok(());
    };
    crate::plot::register_font()?;
    let (tw, th) = (first.width as u32, first.height as u32);
    let width = tw * tiles.len() as u32;
    let height = CAPTION + th + LEGEND;
    let mut buffer = vec![255u8; (width * height * 3) as usize];
    for (t, tile) in tiles.iter().enumerate() {
        if (tile.width, tile.height) != (first.width, first.height) {
            anyhow::bail!("feature strip: frame {} has another image size", tile.index);
        }
        paint_image(&mut buffer, width as usize, t * tile.width, tile);
    }
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (width, height)).into_drawing_area();
        for (t, tile) in tiles.iter().enumerate() {
            let x0 = (t as u32 * tw) as i32;
            let y0 = CAPTION as i32;
            let tracked = tile.keypoints.iter().filter(|k| k.inlier).count();
            let caption = format!(
                "frame {}: {} tracked, {} unmatched, {} on people",
                tile.index,
                tracked,
                tile.keypoints.len() - tracked,
                tile.on_people.len()
            );
            root.draw(&Text::new(
                caption,
                (x0 + 6, 6),
                ("sans-serif", 17).into_font().color(&BLACK),
            ))?;
            for k in &tile.keypoints {
                let colour = if k.inlier { TRACKED } else { UNMATCHED };
                let centre = (x0 + k.x.round() as i32, y0 + k.y.round() as i32);
                root.draw(&Circle::new(centre, 3, colour.stroke_width(1)))?;
            }
            for &(x, y) in &tile.on_people {
                let (cx, cy) = (x0 + x.round() as i32, y0 + y.round() as i32);
                let style = ON_PEOPLE.stroke_width(2);
                root.draw(&PathElement::new(
                    vec![(cx - 3, cy - 3), (cx + 3, cy + 3)],
                    style,
                ))?;
                root.draw(&PathElement::new(
                    vec![(cx - 3, cy + 3), (cx + 3, cy - 3)],
                    style,
                ))?;
            }
        }
        let y = (CAPTION + th + 9) as i32;
        let masked = tiles.iter().any(|t| !t.person.is_empty());
        let mut legend: Vec<(&str, RGBColor)> = vec![(
            "tracked: matched to a map point, kept by the pose optimisation",
            TRACKED,
        )];
        if masked {
            legend.push(("static, unmatched or outlier", UNMATCHED));
            legend.push((
                "on people (found without the mask; the thermal mask rejected them)",
                ON_PEOPLE,
            ));
        } else {
            legend.push((
                "unmatched or outlier (no person mask in this run)",
                UNMATCHED,
            ));
        }
        let mut x = 10;
        for (text, colour) in legend {
            root.draw(&Circle::new((x + 5, y + 8), 5, colour.filled()))?;
            root.draw(&Text::new(
                text,
                (x + 16, y),
                ("sans-serif", 16).into_font().color(&BLACK),
            ))?;
            x += 16 + 8 * text.len() as i32 + 30;
        }
        root.present()?;
    }
    let image = rdh_core::image::Image::from_vec(width as usize, height as usize, 3, buffer)?;
    rdh_core::sequence::write_rgb_png(path, &image)
        .with_context(|| format!("writing the feature strip {}", path.display()))
}

/// Copy a tile's grey image into the strip's RGB buffer, person pixels tinted red.
fn paint_image(buffer: &mut [u8], stride: usize, x0: usize, tile: &StripTile) {
    for y in 0..tile.height {
        for x in 0..tile.width {
            let g = tile.gray[y * tile.width + x];
            let person = tile
                .person
                .get(y * tile.width + x)
                .copied()
                .unwrap_or(false);
            let rgb = if person {
                [g / 2 + 127, g / 2, g / 2]
            } else {
                [g, g, g]
            };
            let at = ((CAPTION as usize + y) * stride + x0 + x) * 3;
            buffer[at..at + 3].copy_from_slice(&rgb);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strip_frames_are_spread_over_the_run() {
        assert_eq!(strip_frames(100, 4), vec![12, 37, 62, 87]);
        assert_eq!(strip_frames(3, 4), vec![0, 1, 2]);
        assert!(strip_frames(0, 4).is_empty());
        assert!(strip_frames(10, 0).is_empty());
    }
}
