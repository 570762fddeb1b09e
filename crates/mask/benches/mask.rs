//! Human mask at the paper rig's depth resolution (512x424).
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

// One copy serves both benches (the register crate keeps it).
#[path = "../../register/benches/support/thread_cpu.rs"]
mod thread_cpu;

use criterion::measurement::Measurement;
use criterion::{criterion_group, criterion_main, Criterion};
use rdh_core::image::{DepthImage, GrayImage, Image, RgbImage};
use rdh_core::{RdhFrame, Rig, ThermalEncoding};
use rdh_mask::{AutoBand, MaskSettings, Masker, ShapeCheck};
use thread_cpu::ThreadCpu;

/// A wall at 3 m, two people at 2 m (grey 60, black-hot), thermal coverage `cover` of the
/// frame's width and height around the centre.
fn frame(w: usize, h: usize, cover: f64) -> RdhFrame {
    let mut f = RdhFrame {
        timestamp: 0.0,
        depth: DepthImage::new(w, h, 1),
        rgb: RgbImage::new(w, h, 3),
        rgb_valid: GrayImage::new(w, h, 1),
        thermal: GrayImage::new(w, h, 1),
        thermal_valid: GrayImage::new(w, h, 1),
    };
    let (x0, x1) = (
        (w as f64 * (0.5 - cover / 2.0)) as usize,
        (w as f64 * (0.5 + cover / 2.0)) as usize,
    );
    let (y0, y1) = (
        (h as f64 * (0.5 - cover / 2.0)) as usize,
        (h as f64 * (0.5 + cover / 2.0)) as usize,
    );
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let person = ((180..240).contains(&x) || (300..350).contains(&x)) && y > 60;
            f.depth.data[i] = if person { 2.0 } else { 3.0 + 0.001 * x as f32 };
            f.rgb_valid.data[i] = 255;
            if (x0..x1).contains(&x) && (y0..y1).contains(&y) {
                f.thermal_valid.data[i] = 255;
                f.thermal.data[i] = if person {
                    60 + (i % 7) as u8
                } else {
                    200 + (i % 5) as u8
                };
            }
        }
    }
    f
}

/// One OpenCV thread, so the numbers are one core's (criterion itself is single-threaded).
fn one_thread() {
    opencv::core::set_num_threads(1).expect("OpenCV thread count");
}

/// Every case at the paper rig's depth resolution, under `group` ("wall": wall time, "cpu":
/// this thread's CPU time, i.e. one core however loaded the machine is).
fn run<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    one_thread();
    let rig = Rig::paper();
    let mut g = c.benchmark_group(group);
    for (name, cover, settings) in [
        ("mask_512x424_wide_coverage", 0.95, MaskSettings::default()),
        ("mask_512x424_paper_coverage", 0.35, MaskSettings::default()),
        (
            "mask_512x424_wide_coverage_shape_check",
            0.95,
            MaskSettings {
                shape_check: Some(ShapeCheck::default()),
                ..MaskSettings::default()
            },
        ),
    ] {
        let f = frame(512, 424, cover);
        let mut masker = Masker::new(&rig, &settings).unwrap();
        assert!(masker.compute(&f).unwrap().person_pixels > 0);
        g.bench_function(name, |b| b.iter(|| masker.compute(&f).unwrap()));
    }
    // The same scene from a radiometric camera: 0.01 K counts, people 33 °C, wall 22 °C,
    // 0.05 K of noise-like texture.
    let mut radiometric = rig;
    if let Some(t) = radiometric.thermal.as_mut() {
        t.encoding = ThermalEncoding::Radiometric16 {
            kelvin_per_count: 0.01,
            kelvin_offset: 0.0,
        };
    }
    for (name, cover) in [
        ("mask_512x424_radiometric16_wide_coverage", 0.95),
        ("mask_512x424_radiometric16_paper_coverage", 0.35),
    ] {
        let f = frame(512, 424, cover);
        let counts: Vec<u16> = f
            .thermal
            .data
            .iter()
            .enumerate()
            .map(|(i, &g)| if g < 128 { 30615 } else { 29515 } + (i % 5) as u16)
            .collect();
        let counts = Image::from_vec(512, 424, 1, counts).unwrap();
        let mut masker = Masker::new(&radiometric, &MaskSettings::default()).unwrap();
        assert!(
            masker
                .compute_radiometric(&f, &counts)
                .unwrap()
                .person_pixels
                > 0
        );
        g.bench_function(name, |b| {
            b.iter(|| masker.compute_radiometric(&f, &counts).unwrap())
        });
    }
    let f = frame(512, 424, 0.95);
    let auto = MaskSettings {
        auto_band: Some(AutoBand::default()),
        ..MaskSettings::default()
    };
    let mut masker = Masker::new(&rig, &auto).unwrap();
    assert!(masker.compute(&f).unwrap().person_pixels > 0);
    g.bench_function("mask_512x424_wide_coverage_auto_band", |b| {
        b.iter(|| masker.compute(&f).unwrap())
    });
    g.finish();
}

fn wall(c: &mut Criterion) {
    run(c, "wall");
}

fn cpu(c: &mut Criterion<ThreadCpu>) {
    run(c, "cpu");
}

criterion_group!(wall_time, wall);
criterion_group! {
    name = cpu_time;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = cpu
}
criterion_main!(wall_time, cpu_time);
