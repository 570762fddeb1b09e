//! Local mapping's new points from matched keypoints, through the cxx bridge, on two keyframes
//! with known poses: points seen by both (descriptors a few bits apart, 0.5 px noise per
//! pyramid level, most without depth), distractor keypoints, and look-alike keypoints moved off
//! the epipolar line. Every new point must join two views of the same world point, lie within
//! the error the pixel noise allows, and the look-alikes must never match.
//!
//! Scenes come from a fixed-seed SplitMix64 generator, so every number here is reproducible.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::Rng;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rdhslam::slam::test_hooks::{triangulate_keyframe_pair, TriangulationKeyframe};
use rdhslam::slam::{OrbKeypoint, Pinhole, SlamSettings, DESCRIPTOR_BYTES};

const CAM: Pinhole = Pinhole {
    fx: 585.0,
    fy: 585.0,
    cx: 320.0,
    cy: 240.0,
};
const NOISE_PX: f64 = 0.5;

/// The owned buffers of one keyframe.
#[derive(Default)]
struct View {
    keypoints: Vec<OrbKeypoint>,
    descriptors: Vec<u8>,
    depth: Vec<f32>,
}

impl View {
    fn push(&mut self, u: f64, v: f64, level: i32, angle: f32, descriptor: &[u8], depth: f32) {
        self.keypoints.push(OrbKeypoint {
            x: u as f32,
            y: v as f32,
            level,
            angle,
            response: 50.0,
            size: 31.0 * 1.2f32.powi(level),
        });
        self.descriptors.extend_from_slice(descriptor);
        self.depth.push(depth);
    }

    fn keyframe(&self, cam_from_world: Isometry3<f64>) -> TriangulationKeyframe<'_> {
        TriangulationKeyframe {
            cam_from_world,
            keypoints: &self.keypoints,
            descriptors: &self.descriptors,
            depth: &self.depth,
        }
    }
}

fn project(cam_from_world: &Isometry3<f64>, p: &Point3<f64>) -> Option<[f64; 2]> {
    let c = cam_from_world * p;
    let uv = [CAM.fx * c.x / c.z + CAM.cx, CAM.fy * c.y / c.z + CAM.cy];
    (c.z > 0.0 && (5.0..635.0).contains(&uv[0]) && (5.0..475.0).contains(&uv[1])).then_some(uv)
}

fn random_descriptor(rng: &mut Rng) -> Vec<u8> {
    (0..DESCRIPTOR_BYTES)
        .map(|_| rng.below(256) as u8)
        .collect()
}

fn flip_bits(rng: &mut Rng, d: &[u8], n: usize) -> Vec<u8> {
    let mut out = d.to_vec();
    for _ in 0..n {
        let bit = rng.below(8 * DESCRIPTOR_BYTES);
        out[bit / 8] ^= 1 << (bit % 8);
    }
    out
}

struct Scene {
    a: View,
    b: View,
    /// World point of each true pair (index in a, index in b).
    truth: Vec<(usize, usize, Point3<f64>)>,
    /// Keypoint indices in a whose look-alike in b is off the epipolar line.
    off_line: Vec<usize>,
}

fn scene(pose_b: &Isometry3<f64>, seed: u64) -> Scene {
    let mut rng = Rng(seed);
    let pose_a = Isometry3::identity();
    let (mut a, mut b) = (View::default(), View::default());
    let mut truth = Vec::new();
    let mut off_line = Vec::new();
    let mut made = 0;
    while made < 450 {
        let z = rng.uniform(2.0, 7.0);
        let p = Point3::new(
            (rng.uniform(10.0, 630.0) - CAM.cx) * z / CAM.fx,
            (rng.uniform(10.0, 470.0) - CAM.cy) * z / CAM.fy,
            z,
        );
        let (Some(ua), Some(ub)) = (project(&pose_a, &p), project(pose_b, &p)) else {
            continue;
        };
        made += 1;
        let level = rng.below(3) as i32;
        let sigma = NOISE_PX * 1.2f64.powi(level);
        let angle = rng.uniform(0.0, 6.0) as f32;
        let d = random_descriptor(&mut rng);
        // A third of a's keypoints have a (far) depth, as the tracker leaves them free.
        let depth = if made % 3 == 0 {
            (z * (1.0 + 0.01 * rng.gaussian())) as f32
        } else {
            0.0
        };
        let ia = a.keypoints.len();
        a.push(
            ua[0] + sigma * rng.gaussian(),
            ua[1] + sigma * rng.gaussian(),
            level,
            angle,
            &d,
            depth,
        );
        let ib = b.keypoints.len();
        let db = flip_bits(&mut rng, &d, 6);
        if made <= 400 {
            b.push(
                ub[0] + sigma * rng.gaussian(),
                ub[1] + sigma * rng.gaussian(),
                level,
                angle + 0.05,
                &db,
                0.0,
            );
            truth.push((ia, ib, p));
        } else {
            // The same descriptor 25 px off its epipolar line (vertical: the baseline is
            // horizontal, so the lines are near rows).
            b.push(ub[0], ub[1] + 25.0, level, angle + 0.05, &db, 0.0);
            off_line.push(ia);
        }
    }
    for _ in 0..150 {
        for view in [&mut a, &mut b] {
            let d = random_descriptor(&mut rng);
            let (u, v) = (rng.uniform(5.0, 635.0), rng.uniform(5.0, 475.0));
            view.push(
                u,
                v,
                rng.below(3) as i32,
                rng.uniform(0.0, 6.0) as f32,
                &d,
                0.0,
            );
        }
    }
    Scene {
        a,
        b,
        truth,
        off_line,
    }
}

fn settings() -> SlamSettings {
    SlamSettings::for_camera(CAM, 640, 480)
}

fn pose(axis_angle: [f64; 3], t: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_scaled_axis(Vector3::from(axis_angle)),
    )
}

#[test]
fn matched_keypoints_become_points_within_the_noise_bound() {
    // b is 30 cm to the right of a, turned 3 degrees towards the scene's centre.
    let pose_b = pose([0.0, -0.05, 0.0], [-0.3, 0.0, 0.0]);
    let s = scene(&pose_b, 7);
    let r = triangulate_keyframe_pair(
        &settings(),
        &s.a.keyframe(Isometry3::identity()),
        &s.b.keyframe(pose_b),
    )
    .unwrap();
    assert!(r.searched);

    let baseline = pose_b.inverse().translation.vector.norm();
    let mut normalised = Vec::new();
    let mut worst: f64 = 0.0;
    for p in &r.points {
        let t = s
            .truth
            .iter()
            .find(|t| t.0 == p.index_a)
            .unwrap_or_else(|| panic!("keypoint {} of a is not a true point", p.index_a));
        assert_eq!(
            t.1, p.index_b,
            "keypoint {} of a joined to the wrong b",
            p.index_a
        );
        assert!(!s.off_line.contains(&p.index_a));
        // Depth error of a two-view triangulation: z^2 / (f b) times the disparity noise.
        let level = s.a.keypoints[p.index_a].level;
        let sigma_px = NOISE_PX * 1.2f64.powi(level) * 2f64.sqrt();
        let sigma_z = t.2.z * t.2.z / (CAM.fx * baseline) * sigma_px;
        let e = (p.position - t.2).norm() / sigma_z;
        worst = worst.max(e);
        normalised.push(e);
    }
    normalised.sort_by(f64::total_cmp);
    let median = normalised[normalised.len() / 2];
    let triangulated = r.points.iter().filter(|p| p.triangulated).count();
    eprintln!(
        "triangulation: {} of {} true pairs made points ({} triangulated, {} from depth), {} \
         matches; error / expected sigma: median {median:.2}, worst {worst:.2}; {} look-alikes \
         off the epipolar line, none matched",
        r.points.len(),
        s.truth.len(),
        triangulated,
        r.points.len() - triangulated,
        r.matches,
        s.off_line.len()
    );
    assert!(
        r.points.len() >= 360,
        "only {} of 400 true pairs",
        r.points.len()
    );
    assert!(median < 1.5, "median error {median} sigma");
    assert!(worst < 6.0, "worst error {worst} sigma");
}

#[test]
fn a_pair_closer_than_the_virtual_baseline_is_not_searched() {
    // 5 cm apart: below the 8 cm virtual stereo baseline, depth is the better measurement.
    let pose_b = pose([0.0, 0.0, 0.0], [-0.05, 0.0, 0.0]);
    let s = scene(&pose_b, 8);
    let r = triangulate_keyframe_pair(
        &settings(),
        &s.a.keyframe(Isometry3::identity()),
        &s.b.keyframe(pose_b),
    )
    .unwrap();
    assert!(!r.searched);
    assert!(r.points.is_empty());
}

#[test]
fn bad_buffers_and_levels_are_refused_with_a_message() {
    let pose_b = pose([0.0, 0.0, 0.0], [-0.3, 0.0, 0.0]);
    let mut s = scene(&pose_b, 9);
    let mut short = s.a.keyframe(Isometry3::identity());
    short.descriptors = &s.a.descriptors[..DESCRIPTOR_BYTES * 3];
    let e = triangulate_keyframe_pair(&settings(), &short, &s.b.keyframe(pose_b)).unwrap_err();
    assert!(e.to_string().contains("descriptor bytes"), "{e}");
    s.b.keypoints[0].level = 9;
    let e = triangulate_keyframe_pair(
        &settings(),
        &s.a.keyframe(Isometry3::identity()),
        &s.b.keyframe(pose_b),
    )
    .unwrap_err();
    assert!(e.to_string().contains("level 9"), "{e}");
}
