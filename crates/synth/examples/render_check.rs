//! Renders a fixed set of sequence configurations into a folder and reports the CPU time per
//! frame, so a change to the renderer can be checked for identical output (`diff -r` of two
//! folders) and for speed.
//!
//! `cargo run -p rdh-synth --example render_check -- OUT_DIR [FILTER]`: every configuration
//! whose name contains FILTER is written to `OUT_DIR/<name>/` with `write_sequence` (a short
//! sequence), and a few frames spread over a longer sequence of the same configuration are
//! rendered and their image buffers hashed into `OUT_DIR/<name>.samples.txt`.
//!
//! Two small calibration sets (both rigs) go to `OUT_DIR/calibration-<rig>/`.
//!
//! `render_check --bench [FILTER [REPEATS]]` only times the sample frames (run it with
//! `RAYON_NUM_THREADS=1` for CPU time without parallel overhead).

// A check tool: any failure should stop it loudly.
#![allow(clippy::expect_used)]

use rdh_synth::world::ThermalOutput;
use rdh_synth::{
    write_calibration_set, write_sequence, CalibrationConfig, Preset, RigChoice, SequenceConfig,
    World,
};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

/// Frames of the short sequence written in full.
const WRITTEN_FRAMES: usize = 3;
/// Length of the longer sequence and the frames of it that are rendered.
const LONG_FRAMES: usize = 120;
const SAMPLES: [usize; 3] = [17, 64, 119];

fn configs() -> Vec<(String, SequenceConfig)> {
    let cases = [
        (Preset::Static, RigChoice::Paper, ThermalOutput::Fixed8),
        (Preset::WalkingXyz, RigChoice::Paper, ThermalOutput::Fixed8),
        (Preset::Loop, RigChoice::Paper, ThermalOutput::Radiometric16),
        (Preset::Crowded, RigChoice::Paper, ThermalOutput::Auto8),
        (
            Preset::WarmDistractors,
            RigChoice::WideThermal,
            ThermalOutput::Fixed8,
        ),
        (
            Preset::WalkingXyz,
            RigChoice::WideThermal,
            ThermalOutput::Radiometric16,
        ),
        (
            Preset::Crowded,
            RigChoice::WideThermal,
            ThermalOutput::Auto8,
        ),
        (
            Preset::WalkingHalfsphere,
            RigChoice::WideThermal,
            ThermalOutput::Fixed8,
        ),
        (Preset::Sitting, RigChoice::Paper, ThermalOutput::Fixed8),
        (Preset::WalkingRpy, RigChoice::Paper, ThermalOutput::Auto8),
    ];
    cases
        .into_iter()
        .map(|(preset, rig, thermal_output)| {
            let name = format!(
                "{}-{}-{}",
                preset.name(),
                rig.name(),
                match thermal_output {
                    ThermalOutput::Fixed8 => "fixed8",
                    ThermalOutput::Auto8 => "auto8",
                    ThermalOutput::Radiometric16 => "radiometric16",
                }
            );
            let config = SequenceConfig {
                preset,
                rig,
                thermal_output,
                frames: WRITTEN_FRAMES,
                seed: 7,
                ..SequenceConfig::default()
            };
            (name, config)
        })
        .collect()
}

/// CPU time of the whole process (all threads), seconds.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |k: usize| {
        fields
            .get(k)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    (ticks(11) + ticks(12)) / 100.0
}

fn fnv(hash: &mut u64, bytes: &[u8]) {
    for b in bytes {
        *hash ^= u64::from(*b);
        *hash = hash.wrapping_mul(0x0000_0100_0000_01B3);
    }
}

fn samples(name: &str, config: &SequenceConfig, out: &Path) -> (f64, f64) {
    let long = SequenceConfig {
        frames: LONG_FRAMES,
        ..*config
    };
    let world = World::new(&long).expect("world");
    let mut text = String::new();
    let (mut render_cpu, mut image_cpu) = (0.0, 0.0);
    for i in SAMPLES {
        let c0 = cpu_seconds();
        let render = world.render_frame(i);
        let c1 = cpu_seconds();
        let images = world.images_with_agc(&render, Some([21.0, 35.0]));
        let c2 = cpu_seconds();
        render_cpu += c1 - c0;
        image_cpu += c2 - c1;
        let mut h = 0xCBF2_9CE4_8422_2325u64;
        fnv(&mut h, &images.rgb.data);
        for d in [&images.depth.data, &images.depth_true.data] {
            for v in d.iter() {
                fnv(&mut h, &v.to_le_bytes());
            }
        }
        match &images.thermal {
            rdh_core::ThermalImage::Grey8(g) => fnv(&mut h, &g.data),
            rdh_core::ThermalImage::Counts16(c) => {
                for v in &c.data {
                    fnv(&mut h, &v.to_le_bytes());
                }
            }
        }
        for g in [
            &images.mask,
            &images.registered_rgb_valid,
            &images.registered_thermal,
            &images.registered_thermal_valid,
        ] {
            fnv(&mut h, &g.data);
        }
        fnv(&mut h, &images.registered_rgb.data);
        let people = serde_json::to_string(&render.people).expect("people");
        let _ = writeln!(text, "frame {i} images {h:016x} people {people}");
    }
    std::fs::write(out.join(format!("{name}.samples.txt")), text).expect("write samples");
    let n = SAMPLES.len() as f64;
    (render_cpu / n, image_cpu / n)
}

/// Per configuration, the least CPU time of `render_frame` and of `images_with_agc` over
/// `repeats` renders of the sample frames (the least is the one least disturbed by other load).
fn bench(filter: &str, repeats: usize) {
    println!("config  render_frame CPU-s/frame  images CPU-s/frame  (least of {repeats})");
    let (mut total_render, mut total_images, mut count) = (0.0, 0.0, 0.0);
    for (name, config) in configs() {
        if !name.contains(filter) {
            continue;
        }
        let c0 = cpu_seconds();
        let world = World::new(&SequenceConfig {
            frames: LONG_FRAMES,
            ..config
        })
        .expect("world");
        let setup = cpu_seconds() - c0;
        let (mut render, mut images) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..repeats {
            let (mut r, mut m) = (0.0, 0.0);
            for i in SAMPLES {
                let c0 = cpu_seconds();
                let frame = world.render_frame(i);
                let c1 = cpu_seconds();
                let _ = world.images_with_agc(&frame, Some([21.0, 35.0]));
                r += c1 - c0;
                m += cpu_seconds() - c1;
            }
            render = f64::min(render, r / SAMPLES.len() as f64);
            images = f64::min(images, m / SAMPLES.len() as f64);
        }
        println!("{name:45} {render:7.3} {images:7.3}   (World::new {setup:.3} CPU-s)");
        total_render += render;
        total_images += images;
        count += 1.0;
    }
    if count > 0.0 {
        println!(
            "{:45} {:7.3} {:7.3}",
            "mean",
            total_render / count,
            total_images / count
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).is_some_and(|a| a == "--bench") {
        let filter = args.get(2).cloned().unwrap_or_default();
        let repeats = args.get(3).and_then(|r| r.parse().ok()).unwrap_or(3);
        bench(&filter, repeats);
        return;
    }
    let out = Path::new(args.get(1).map_or("/tmp/render-check", |s| s.as_str()));
    let filter = args.get(2).cloned().unwrap_or_default();
    std::fs::create_dir_all(out).expect("output folder");
    let (mut total_write, mut total_render, mut total_images) = (0.0, 0.0, 0.0);
    let mut count = 0.0;
    println!("config  write_sequence CPU-s/frame  render_frame CPU-s/frame  images CPU-s/frame");
    for (name, config) in configs() {
        if !name.contains(&filter) {
            continue;
        }
        let dir = out.join(&name);
        let wall = Instant::now();
        let c0 = cpu_seconds();
        write_sequence(&config, &dir, true, &|_| {}).expect("write_sequence");
        let write = (cpu_seconds() - c0) / WRITTEN_FRAMES as f64;
        let (render, images) = samples(&name, &config, out);
        println!(
            "{name:45} {write:7.3} {render:7.3} {images:7.3}   ({:.1} s wall)",
            wall.elapsed().as_secs_f64()
        );
        total_write += write;
        total_render += render;
        total_images += images;
        count += 1.0;
    }
    for rig in [RigChoice::Paper, RigChoice::WideThermal] {
        let name = format!("calibration-{}", rig.name());
        if !name.contains(&filter) {
            continue;
        }
        let config = CalibrationConfig {
            views: 4,
            solo_views: [1, 1, 1],
            rig,
            ..CalibrationConfig::default()
        };
        let c0 = cpu_seconds();
        write_calibration_set(&config, &out.join(&name), true, &|_| {}).expect("calibration");
        println!("{name:45} {:7.3} CPU-s", cpu_seconds() - c0);
    }
    if count > 0.0 {
        println!(
            "{:45} {:7.3} {:7.3} {:7.3}",
            "mean",
            total_write / count,
            total_render / count,
            total_images / count
        );
    }
}
