//! The optimised registration against a straightforward reference implementation of the
//! model (the crate's original per-pixel code: lift, move, project, z-buffer, sample, plus a
//! per-pixel search for the depth guesses of narrow holes), on a
//! real synthetic frame of the paper rig and of the wide-thermal rig.
//!
//! Tolerance: the optimised code pre-rotates the bearings (`z (R b) + t` instead of
//! `R (z b) + t`), which changes float rounding only. So a handful of pixels exactly on a
//! view / occlusion boundary may flip validity (at most 0.01 % of the pixels), and colour /
//! thermal values of pixels valid in both differ by at most 1 grey level (a bilinear value
//! within float rounding of a .5 boundary).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::too_many_arguments,
    missing_docs
)]

use rdh_core::{PinholeCamera, Pose, RawFrame, Rig, Sequence, SequenceOptions};
use rdh_register::{RegisterOptions, Registrar, Sampling};
use rdh_synth::world::{Preset, RigChoice, SequenceConfig, Timing};

fn monotonic_radius(cam: &PinholeCamera) -> f64 {
    let d = cam.distortion;
    let mut r: f64 = 0.0;
    while r < 10.0 {
        let r2 = r * r;
        let deriv = 1.0 + 3.0 * d.k1 * r2 + 5.0 * d.k2 * r2 * r2 + 7.0 * d.k3 * r2 * r2 * r2;
        if deriv <= 0.0 {
            return r;
        }
        r += 0.001;
    }
    f64::INFINITY
}

/// Reference registration of one target: (values, validity).
fn reference(
    reg: &Registrar,
    z: &[f32],
    cam: &PinholeCamera,
    pose: &Pose,
    image: &[u8],
    c: usize,
    sampling: Sampling,
    o: &RegisterOptions,
) -> (Vec<u8>, Vec<u8>) {
    let d = reg.rig().depth;
    let (dw, n) = (d.width, z.len());
    let identity =
        *cam == d && pose.rotation.angle() < 1e-9 && pose.translation.vector.norm() < 1e-9;
    if identity {
        // Pixel for pixel the depth camera: copied where there is depth.
        let valid: Vec<u8> = z.iter().map(|&zi| if zi > 0.0 { 255 } else { 0 }).collect();
        let out = (0..n * c)
            .map(|k| if z[k / c] > 0.0 { image[k] } else { 0 })
            .collect();
        return (out, valid);
    }
    let rot = pose.rotation.to_rotation_matrix().into_inner();
    let tr = pose.translation.vector;
    let r = |i, j| rot[(i, j)] as f32;
    let dist = cam.distortion.to_array().map(|v| v as f32);
    let half_diag =
        ((cam.width as f64 / cam.fx).powi(2) + (cam.height as f64 / cam.fy).powi(2)).sqrt();
    let r_max = monotonic_radius(cam).min(3.0 * half_diag);
    let r2_max = (r_max * r_max).min(f32::MAX as f64) as f32;
    let mut proj = vec![[0f32; 3]; n];
    for i in 0..n {
        let Some(b) = reg.bearing(i % dw, i / dw) else {
            continue;
        };
        let zi = z[i];
        if zi <= 0.0 {
            continue;
        }
        let (x, y) = (b[0] * zi, b[1] * zi);
        let zt = r(2, 0) * x + r(2, 1) * y + r(2, 2) * zi + tr.z as f32;
        if zt <= 1e-4 {
            continue;
        }
        let xt = r(0, 0) * x + r(0, 1) * y + r(0, 2) * zi + tr.x as f32;
        let yt = r(1, 0) * x + r(1, 1) * y + r(1, 2) * zi + tr.y as f32;
        let (mut xn, mut yn) = (xt / zt, yt / zt);
        let rr = xn * xn + yn * yn;
        if rr > r2_max {
            continue;
        }
        let [k1, k2, p1, p2, k3] = dist;
        let radial = 1.0 + rr * (k1 + rr * (k2 + rr * k3));
        let xd = xn * radial + 2.0 * p1 * xn * yn + p2 * (rr + 2.0 * xn * xn);
        let yd = yn * radial + p1 * (rr + 2.0 * yn * yn) + 2.0 * p2 * xn * yn;
        xn = xd;
        yn = yd;
        let u = cam.fx as f32 * xn + cam.cx as f32;
        let v = cam.fy as f32 * yn + cam.cy as f32;
        if u >= -0.5 && v >= -0.5 && u < cam.width as f32 - 0.5 && v < cam.height as f32 - 0.5 {
            proj[i] = [u, v, zt];
        }
    }
    let ratio = (cam.fx / d.fx).max(1.0) as f32;
    let cell = (ratio * o.zbuffer_cell).max(1.0);
    let gw = ((cam.width as f32 / cell).ceil() as usize).max(1) + 1;
    let gh = ((cam.height as f32 / cell).ceil() as usize).max(1) + 1;
    let cell_of = |u: f32, v: f32| {
        let cx = ((u + 0.5) / cell) as usize;
        let cy = ((v + 0.5) / cell) as usize;
        cy.min(gh - 1) * gw + cx.min(gw - 1)
    };
    if o.occlusion {
        let mut zbuf = vec![f32::INFINITY; gw * gh];
        for p in &proj {
            if p[2] > 0.0 {
                let k = cell_of(p[0], p[1]);
                zbuf[k] = zbuf[k].min(p[2]);
            }
        }
        for p in proj.iter_mut() {
            if p[2] > 0.0 {
                let k = cell_of(p[0], p[1]);
                if p[2] > zbuf[k] + o.occlusion_tolerance + o.occlusion_tolerance_rel * p[2] {
                    p[2] = 0.0;
                }
            }
        }
    }
    let (w, h) = (cam.width, cam.height);
    let px = |x: usize, y: usize, ch: usize| image[(y * w + x) * c + ch] as f32;
    let mut out = vec![0u8; n * c];
    let mut valid = vec![0u8; n];
    for (i, p) in proj.iter().enumerate() {
        let [u, v, zt] = *p;
        if zt <= 0.0 {
            continue;
        }
        valid[i] = 255;
        for ch in 0..c {
            out[i * c + ch] = match sampling {
                Sampling::Nearest => {
                    let x = ((u + 0.5) as usize).min(w - 1);
                    let y = ((v + 0.5) as usize).min(h - 1);
                    px(x, y, ch) as u8
                }
                Sampling::Bilinear => {
                    let (uf, vf) = (u.max(0.0), v.max(0.0));
                    let x0 = (uf.floor() as usize).min(w - 1);
                    let y0 = (vf.floor() as usize).min(h - 1);
                    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
                    let ax = (uf - x0 as f32).min(1.0);
                    let ay = (vf - y0 as f32).min(1.0);
                    let val = (1.0 - ax) * (1.0 - ay) * px(x0, y0, ch)
                        + ax * (1.0 - ay) * px(x1, y0, ch)
                        + (1.0 - ax) * ay * px(x0, y1, ch)
                        + ax * ay * px(x1, y1, ch);
                    (val + 0.5) as u8
                }
            };
        }
    }
    (out, valid)
}

/// Reference depth guesses: a hole pixel takes the larger of the nearest measured depths to
/// its left and right when they are at most `max_gap` + 1 pixels apart; otherwise, the same
/// along its column (measured depths only).
fn reference_guesses(z: &[f32], w: usize, max_gap: usize) -> Vec<f32> {
    let h = z.len() / w;
    let bound = |x: usize, y: usize, dx: isize, dy: isize| -> Option<(f32, usize)> {
        let (mut x, mut y, mut steps) = (x as isize, y as isize, 0usize);
        loop {
            x += dx;
            y += dy;
            steps += 1;
            if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
                return None;
            }
            let v = z[y as usize * w + x as usize];
            if v > 0.0 {
                return Some((v, steps));
            }
        }
    };
    let mut out = z.to_vec();
    for y in 0..h {
        for x in 0..w {
            if z[y * w + x] > 0.0 {
                continue;
            }
            for (dx, dy) in [(1, 0), (0, 1)] {
                if let (Some((a, sa)), Some((b, sb))) = (bound(x, y, -dx, -dy), bound(x, y, dx, dy))
                {
                    if sa + sb - 1 <= max_gap {
                        out[y * w + x] = a.max(b);
                        break;
                    }
                }
            }
        }
    }
    out
}

fn compare(name: &str, got: (&[u8], &[u8]), want: (Vec<u8>, Vec<u8>), c: usize, nearest: bool) {
    let n = want.1.len();
    let mut flips = 0;
    let mut both = 0;
    let mut jumps = 0;
    for i in 0..n {
        if got.1[i] != want.1[i] {
            flips += 1;
            continue;
        }
        if want.1[i] > 0 {
            both += 1;
        }
        for ch in 0..c {
            let (a, b) = (got.0[i * c + ch], want.0[i * c + ch]);
            if nearest && a.abs_diff(b) > 1 {
                // A sample within float rounding of a pixel edge picks the neighbour.
                jumps += 1;
                continue;
            }
            assert!(
                a.abs_diff(b) <= 1,
                "{name}: pixel {i} channel {ch}: {a} vs {b}"
            );
        }
    }
    assert!(
        jumps * 10_000 <= n * c,
        "{name}: {jumps} nearest samples differ"
    );
    assert!(both > n / 50, "{name}: only {both} pixels valid");
    assert!(
        flips * 10_000 <= n,
        "{name}: validity differs on {flips} of {n} pixels"
    );
}

#[test]
fn optimised_registration_matches_the_reference_model() {
    for rig_choice in [RigChoice::Paper, RigChoice::WideThermal] {
        let dir = tempfile::tempdir().unwrap();
        let config = SequenceConfig {
            preset: Preset::WalkingXyz,
            frames: 1,
            rig: rig_choice,
            timing: Timing::synchronous(),
            ..SequenceConfig::default()
        };
        rdh_synth::write_sequence(&config, dir.path(), false, &|_| {}).unwrap();
        let seq = Sequence::open(dir.path(), &SequenceOptions::default()).unwrap();
        let rig: Rig = seq.rig.unwrap();
        let raw: RawFrame = seq.load(0).unwrap();
        for (sampling, hole_fill) in [
            (Sampling::Bilinear, 0),
            (Sampling::Bilinear, 8),
            (Sampling::Nearest, 8),
        ] {
            let o = RegisterOptions {
                rgb_sampling: sampling,
                thermal_sampling: sampling,
                hole_fill,
                ..RegisterOptions::default()
            };
            let mut reg = Registrar::new(&rig, &o).unwrap();
            let f = reg.register(&raw).unwrap();
            let z = &reference_guesses(&f.depth.data, rig.depth.width, hole_fill);
            if hole_fill > 0 {
                let guessed = (0..z.len())
                    .filter(|&i| f.depth.data[i] == 0.0 && z[i] > 0.0)
                    .count();
                // The synthetic depth's edge dropouts and flying-pixel rejections.
                assert!(guessed > 500, "{guessed} holes guessed");
                assert!(f.depth.data.iter().zip(z).all(|(a, b)| *a == 0.0 || a == b));
            }
            let want = reference(
                &reg,
                z,
                &rig.rgb,
                &rig.rgb_from_depth,
                &raw.rgb.data,
                3,
                sampling,
                &o,
            );
            let nearest = sampling == Sampling::Nearest;
            compare("rgb", (&f.rgb.data, &f.rgb_valid.data), want, 3, nearest);
            let t = rig.thermal.unwrap();
            let Some(rdh_core::ThermalImage::Grey8(img)) = raw.thermal.as_ref() else {
                panic!("the synthetic default thermal image is 8-bit");
            };
            let want = reference(
                &reg,
                z,
                &t.camera,
                &t.thermal_from_depth,
                &img.data,
                1,
                sampling,
                &o,
            );
            compare(
                "thermal",
                (&f.thermal.data, &f.thermal_valid.data),
                want,
                1,
                nearest,
            );
        }
    }
}
