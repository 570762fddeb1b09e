//! Registration at the paper rig's resolution (depth 512x424, RGB 1920x1080, thermal 1024x768).
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

#[path = "support/thread_cpu.rs"]
mod thread_cpu;

use criterion::measurement::Measurement;
use criterion::{criterion_group, criterion_main, Criterion};
use rdh_core::image::{DepthMmImage, GrayImage, RgbImage};
use rdh_core::{RawFrame, Rig};
use rdh_register::{RegisterOptions, Registrar, Sampling};
use thread_cpu::ThreadCpu;

/// A wall at 3 m with a 1.5 m near block in the middle (so the z-buffer has work to do).
fn frame(rig: &Rig) -> RawFrame {
    let (w, h) = (rig.depth.width, rig.depth.height);
    let mut depth = DepthMmImage::new(w, h, 1);
    for y in 0..h {
        for x in 0..w {
            let near = (200..300).contains(&x) && (100..380).contains(&y);
            depth.data[y * w + x] = if near { 1500 } else { 3000 + (x as u16 % 17) };
        }
    }
    let mut rgb = RgbImage::new(rig.rgb.width, rig.rgb.height, 3);
    for (i, v) in rgb.data.iter_mut().enumerate() {
        *v = (i.wrapping_mul(2654435761) >> 13) as u8;
    }
    let t = rig.thermal.expect("paper rig has thermal").camera;
    let mut thermal = GrayImage::new(t.width, t.height, 1);
    for (i, v) in thermal.data.iter_mut().enumerate() {
        *v = (i.wrapping_mul(40503) >> 7) as u8;
    }
    RawFrame {
        index: 0,
        timestamp: 0.0,
        rgb,
        depth,
        thermal: Some(thermal.into()),
    }
}

/// Every case at the paper rig's resolution, under `group` ("wall": wall time, "cpu": this
/// thread's CPU time, i.e. one core however loaded the machine is).
fn run<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    let rig = Rig::paper();
    let raw = frame(&rig);
    let mut g = c.benchmark_group(group);
    for (name, opts) in [
        ("register_512x424_bilinear", RegisterOptions::default()),
        (
            "register_512x424_nearest_thermal",
            RegisterOptions {
                thermal_sampling: Sampling::Nearest,
                ..RegisterOptions::default()
            },
        ),
    ] {
        let mut reg = Registrar::new(&rig, &opts).unwrap();
        let mut out = reg.register(&raw).unwrap();
        g.bench_function(name, |b| {
            b.iter(|| reg.register_into(&raw, &mut out).unwrap())
        });
    }
    // A radiometric camera: the same scene as 16-bit counts (0.01 K, about 20–45 °C).
    let mut radiometric = rig;
    if let Some(t) = radiometric.thermal.as_mut() {
        t.encoding = rdh_core::ThermalEncoding::Radiometric16 {
            kelvin_per_count: 0.01,
            kelvin_offset: 0.0,
        };
    }
    let mut raw16 = raw.clone();
    if let Some(rdh_core::ThermalImage::Grey8(g)) = &raw.thermal {
        let counts = g.data.iter().map(|v| 29315 + 10 * *v as u16).collect();
        raw16.thermal = Some(
            rdh_core::image::Image::from_vec(g.width, g.height, 1, counts)
                .unwrap()
                .into(),
        );
    }
    let mut reg = Registrar::new(&radiometric, &RegisterOptions::default()).unwrap();
    let mut out = reg.register(&raw16).unwrap();
    let mut counts = rdh_core::image::Image::new(0, 0, 1);
    g.bench_function("register_512x424_radiometric16", |b| {
        b.iter(|| {
            reg.register_radiometric_into(&raw16, &mut out, &mut counts)
                .unwrap()
        })
    });
    let mut wide = rig;
    wide.thermal = None;
    let mut raw_no_thermal = raw.clone();
    raw_no_thermal.thermal = None;
    let mut reg = Registrar::new(&wide, &RegisterOptions::default()).unwrap();
    let mut out = reg.register(&raw_no_thermal).unwrap();
    g.bench_function("register_512x424_rgb_only", |b| {
        b.iter(|| reg.register_into(&raw_no_thermal, &mut out).unwrap())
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
