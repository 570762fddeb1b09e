//! PNG plots of trajectories (top view) and of errors over time, drawn with `plotters`.
//!
//! The top view shows the two world axes along which the trajectories extend most, so it is a
//! floor plan whatever the world frame's "up" axis is. The font (DejaVu Sans, Debian's
//! `fonts-dejavu-core`) is compiled in, so the binary draws text on any machine.

use anyhow::{anyhow, Context, Result};
use nalgebra::Point3;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

const FONT: &[u8] = include_bytes!("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf");
const COLOURS: [RGBColor; 5] = [
    RGBColor(0, 0, 0),
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// A trajectory to draw in the top view.
pub struct PathSeries<'a> {
    /// Legend text.
    pub label: &'a str,
    /// Camera centres in the world frame.
    pub positions: Vec<Point3<f64>>,
}

/// An error curve over time.
pub struct ErrorSeries<'a> {
    /// Legend text.
    pub label: &'a str,
    /// `(time in s since the first sample, error in m)`.
    pub samples: Vec<(f64, f64)>,
}

/// Make the compiled-in font plotters' "sans-serif" (once per process).
pub fn register_font() -> Result<()> {
    static ONCE: Once = Once::new();
    let mut result = Ok(());
    ONCE.call_once(|| {
        for style in [FontStyle::Normal, FontStyle::Bold] {
            if plotters::style::register_font("sans-serif", style, FONT).is_err() {
                result = Err(anyhow!("the compiled-in plot font does not parse"));
            }
        }
    });
    result
}

fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    (lo - pad, hi + pad)
}

/// The two axes (0 = x, 1 = y, 2 = z) with the largest extent, in ascending order.
fn floor_axes(paths: &[PathSeries]) -> (usize, usize) {
    let extent = |axis: usize| {
        let (lo, hi) = padded_range(
            paths
                .iter()
                .flat_map(|s| s.positions.iter().map(move |p| p[axis])),
        );
        hi - lo
    };
    let mut axes = [0usize, 1, 2];
    axes.sort_by(|a, b| extent(*b).total_cmp(&extent(*a)));
    let (a, b) = (axes[0].min(axes[1]), axes[0].max(axes[1]));
    (a, b)
}

/// Draw a top view of `paths` (left) and `errors` over time (right) into a PNG at `path`,
/// written atomically.
pub fn write_trajectory_plot(
    path: &Path,
    title: &str,
    paths: &[PathSeries],
    errors: &[ErrorSeries],
) -> Result<()> {
    register_font()?;
    let (width, height) = (1600u32, 720u32);
    let mut buffer = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (width, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 26))?;
        let (left, right) = root.split_horizontally(width / 2);
        draw_top_view(&left, paths)?;
        draw_errors(&right, errors)?;
        root.present()?;
    }
    let image = rdh_core::image::Image::from_vec(width as usize, height as usize, 3, buffer)?;
    rdh_core::sequence::write_rgb_png(path, &image)
        .with_context(|| format!("writing plot {}", path.display()))?;
    Ok(())
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

fn draw_top_view(area: &Area, paths: &[PathSeries]) -> Result<()> {
    let (a, b) = floor_axes(paths);
    let names = ["x", "y", "z"];
    let (mut x0, mut x1) =
        padded_range(paths.iter().flat_map(|s| s.positions.iter().map(|p| p[a])));
    let (mut y0, mut y1) =
        padded_range(paths.iter().flat_map(|s| s.positions.iter().map(|p| p[b])));
    // Equal scale on both axes, so the floor plan is not distorted.
    let span = (x1 - x0).max(y1 - y0);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    (x0, x1, y0, y1) = (
        cx - span / 2.0,
        cx + span / 2.0,
        cy - span / 2.0,
        cy + span / 2.0,
    );
    let mut chart = ChartBuilder::on(area)
        .caption("top view", ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(format!("{} [m]", names[a]))
        .y_desc(format!("{} [m]", names[b]))
        .draw()?;
    for (i, series) in paths.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let style = ShapeStyle::from(&colour).stroke_width(if i == 0 { 3 } else { 2 });
        chart
            .draw_series(LineSeries::new(
                series.positions.iter().map(|p| (p[a], p[b])),
                style,
            ))?
            .label(series.label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
        if let Some(first) = series.positions.first() {
            chart.draw_series(std::iter::once(Circle::new(
                (first[a], first[b]),
                5,
                colour.filled(),
            )))?;
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

fn draw_errors(area: &Area, errors: &[ErrorSeries]) -> Result<()> {
    let (t0, t1) = padded_range(errors.iter().flat_map(|s| s.samples.iter().map(|p| p.0)));
    let (_, e1) = padded_range(errors.iter().flat_map(|s| s.samples.iter().map(|p| p.1)));
    let mut chart = ChartBuilder::on(area)
        .caption("position error over time", ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(t0..t1, 0.0..e1.max(1e-3))?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc("error [m]")
        .draw()?;
    for (i, series) in errors.iter().enumerate() {
        let colour = COLOURS[(i + 1) % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(
                series.samples.iter().copied(),
                colour.stroke_width(2),
            ))?
            .label(series.label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
    }
    if !errors.is_empty() {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_a_png_that_shows_the_paths() {
        let circle = |r: f64| -> Vec<Point3<f64>> {
            (0..100)
                .map(|i| {
                    let a = i as f64 / 100.0 * std::f64::consts::TAU;
                    Point3::new(r * a.cos(), 0.1, r * a.sin())
                })
                .collect()
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plot.png");
        write_trajectory_plot(
            &path,
            "test",
            &[
                PathSeries {
                    label: "truth",
                    positions: circle(1.0),
                },
                PathSeries {
                    label: "estimate",
                    positions: circle(1.1),
                },
            ],
            &[ErrorSeries {
                label: "estimate",
                samples: (0..100).map(|i| (i as f64 * 0.1, 0.1)).collect(),
            }],
        )
        .unwrap();
        let img = image::open(&path).unwrap().into_rgb8();
        assert_eq!(img.dimensions(), (1600, 720));
        // The reference path is drawn in black and the estimate in blue: both must be present.
        let count = |c: [u8; 3]| img.pixels().filter(|p| p.0 == c).count();
        assert!(count([0, 0, 0]) > 500, "black pixels {}", count([0, 0, 0]));
        assert!(count([31, 119, 180]) > 500);
        // Top view uses x and z (the y extent is zero).
        assert_eq!(
            floor_axes(&[PathSeries {
                label: "",
                positions: circle(1.0)
            }]),
            (0, 2)
        );
    }
}
