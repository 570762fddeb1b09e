//! Synthetic calibration sets with known truth: a board posed in front of a rig, its corners
//! projected through known cameras with optional noise, and optionally rendered as images.
//! Used by the tests of this crate and available to others' tests.
//!
//! A view is made by choosing an "aim" camera (weighted round robin over the cameras), a target pixel in
//! the central part of its image and a distance at which the corner grid spans a chosen share of
//! that image's width, and placing the board's centre on that ray,
//! tilted by up to `max_tilt` about its x and y axes and turned by up to 25° about its normal.
//! A camera sees the view when every corner projects inside its image with a margin.

use crate::board::Board;
use crate::detect::{canonical_order, Detection, DetectionMethod};
use crate::pipeline::{CameraObservations, Observation};
use crate::render::Rng;
use nalgebra::{Point2, Translation3, UnitQuaternion, Vector3};
use rdh_core::{PinholeCamera, Pose};

/// A rig to simulate: cameras and their poses relative to the first (the reference).
#[derive(Debug, Clone, PartialEq)]
pub struct SimRig {
    /// Names of the cameras.
    pub names: Vec<String>,
    /// The cameras.
    pub cameras: Vec<PinholeCamera>,
    /// `camera_from_reference` per camera (identity for the first).
    pub from_reference: Vec<Pose>,
}

impl SimRig {
    /// The paper's rig: `ir` (the depth camera), `rgb`, `thermal`.
    pub fn paper() -> SimRig {
        let rig = rdh_core::Rig::paper();
        let mut names = vec!["ir".to_string(), "rgb".to_string()];
        let mut cameras = vec![rig.depth, rig.rgb];
        let mut from_reference = vec![Pose::identity(), rig.rgb_from_depth];
        if let Some(t) = rig.thermal {
            names.push("thermal".into());
            cameras.push(t.camera);
            from_reference.push(t.thermal_from_depth);
        }
        SimRig {
            names,
            cameras,
            from_reference,
        }
    }

    /// The same rig with every camera's images scaled by its factor.
    pub fn scaled(&self, factors: &[f64]) -> SimRig {
        SimRig {
            cameras: self
                .cameras
                .iter()
                .zip(factors)
                .map(|(c, f)| c.scaled(*f))
                .collect(),
            ..self.clone()
        }
    }
}

/// Settings of a synthetic set.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// Views to generate.
    pub views: usize,
    /// Smallest share of the aim camera's image width the board's corner grid spans.
    pub min_fill: f64,
    /// Largest share.
    pub max_fill: f64,
    /// Largest tilt about the board's x and y axes, radians.
    pub max_tilt: f64,
    /// Corner noise, pixels (standard deviation per coordinate).
    pub noise_px: f64,
    /// Probability that a non-reference camera numbers a view's corners the other way round.
    pub flip_probability: f64,
    /// Margin that every corner keeps from the image border, pixels.
    pub margin_px: f64,
    /// Share of the aim camera's image (centred, per axis) where board centres are placed.
    pub aim_region: f64,
    /// Relative number of views aimed at each camera (empty: the same for all).
    pub aim_weights: Vec<f64>,
    /// Seed.
    pub seed: u64,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            views: 60,
            min_fill: 0.4,
            max_fill: 0.8,
            max_tilt: 0.9,
            noise_px: 0.05,
            flip_probability: 0.3,
            margin_px: 8.0,
            aim_region: 0.6,
            aim_weights: Vec::new(),
            seed: 42,
        }
    }
}

/// A generated set: poses, per-camera observations, and which views were flipped.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSet {
    /// Views' names.
    pub names: Vec<String>,
    /// `reference_from_board` per view.
    pub reference_from_board: Vec<Pose>,
    /// Per camera, the corner observations (files are `None`).
    pub observations: Vec<CameraObservations>,
    /// Per camera and view, whether its corner order was reversed relative to the reference.
    pub flipped: Vec<Vec<bool>>,
}

/// The board's pose for a centre target in a camera frame and a tilt.
pub fn board_pose(board: &Board, target: Vector3<f64>, rotation: UnitQuaternion<f64>) -> Pose {
    let c = board.centre().coords;
    Pose::from_parts(Translation3::from(target - rotation * c), rotation)
}

/// Project the board; `None` unless every corner lies inside the image by `margin` pixels.
pub fn project_visible(
    board: &Board,
    camera: &PinholeCamera,
    cam_from_board: &Pose,
    margin: f64,
) -> Option<Vec<Point2<f64>>> {
    board
        .object_points()
        .iter()
        .map(|p| {
            let q = camera.project(&(cam_from_board * p))?;
            (q.x >= margin
                && q.y >= margin
                && q.x <= camera.width as f64 - 1.0 - margin
                && q.y <= camera.height as f64 - 1.0 - margin)
                .then_some(q)
        })
        .collect()
}

/// Generate a synthetic set for a rig.
pub fn generate(rig: &SimRig, board: &Board, options: &SimOptions) -> SimSet {
    let mut rng = Rng::new(options.seed);
    let n_cams = rig.cameras.len();
    let names: Vec<String> = (0..options.views).map(|v| format!("{v:03}")).collect();
    let mut poses = Vec::new();
    let mut views = vec![Vec::new(); n_cams];
    let mut flipped = vec![Vec::new(); n_cams];
    let weights: Vec<f64> = if options.aim_weights.len() == n_cams {
        options.aim_weights.clone()
    } else {
        vec![1.0; n_cams]
    };
    let total: f64 = weights.iter().sum();
    let mut credit = vec![0.0; n_cams];
    for _ in 0..options.views {
        // Deterministic weighted round robin: the camera with the most accumulated credit.
        for (c, w) in credit.iter_mut().zip(&weights) {
            *c += w / total;
        }
        let aim = (0..n_cams)
            .max_by(|&a, &b| credit[a].total_cmp(&credit[b]))
            .unwrap_or(0);
        credit[aim] -= 1.0;
        let cam = &rig.cameras[aim];
        let (u, w) = (rng.uniform(), rng.uniform());
        let px = Point2::new(
            cam.width as f64 * (0.5 + options.aim_region * (u - 0.5)),
            cam.height as f64 * (0.5 + options.aim_region * (w - 0.5)),
        );
        let fill = options.min_fill + (options.max_fill - options.min_fill) * rng.uniform();
        let grid_width = (board.cols - 1) as f64 * board.square;
        let dist = cam.fx * grid_width / (fill * cam.width as f64);
        let target = cam
            .unproject(&px, dist)
            .map(|p| p.coords)
            .unwrap_or_else(|| Vector3::new(0.0, 0.0, dist));
        let rotation = UnitQuaternion::from_euler_angles(
            options.max_tilt * (2.0 * rng.uniform() - 1.0),
            options.max_tilt * (2.0 * rng.uniform() - 1.0),
            0.45 * (2.0 * rng.uniform() - 1.0),
        );
        let aim_from_board = board_pose(board, target, rotation);
        let reference_from_board = rig.from_reference[aim].inverse() * aim_from_board;
        poses.push(reference_from_board);
        for c in 0..n_cams {
            let cam_from_board = rig.from_reference[c] * reference_from_board;
            let seen = project_visible(board, &rig.cameras[c], &cam_from_board, options.margin_px);
            let flip = c > 0 && rng.uniform() < options.flip_probability;
            match seen {
                Some(points) => {
                    let noisy: Vec<Point2<f64>> = points
                        .iter()
                        .map(|p| {
                            Point2::new(
                                p.x + options.noise_px * rng.normal(),
                                p.y + options.noise_px * rng.normal(),
                            )
                        })
                        .collect();
                    // The detector's canonical order, then possibly the other one; record
                    // whether the result is reversed relative to the true (board) order.
                    let canonical = canonical_order(board, noisy.clone());
                    let reversed_by_canonical = canonical.first() != noisy.first();
                    let corners = if flip {
                        board.reversed(&canonical)
                    } else {
                        canonical
                    };
                    flipped[c].push(reversed_by_canonical != flip);
                    views[c].push(Observation::Found(Detection {
                        corners,
                        method: DetectionMethod::Given,
                    }));
                }
                None => {
                    flipped[c].push(false);
                    views[c].push(Observation::NotFound);
                }
            }
        }
    }
    let observations = (0..n_cams)
        .map(|c| CameraObservations {
            name: rig.names[c].clone(),
            size: (rig.cameras[c].width, rig.cameras[c].height),
            files: vec![None; options.views],
            views: std::mem::take(&mut views[c]),
            known: None,
        })
        .collect();
    // Flips relative to the reference camera's order in each view.
    let reference_flips = flipped[0].clone();
    let relative = flipped
        .iter()
        .map(|f| {
            f.iter()
                .zip(&reference_flips)
                .map(|(a, b)| a != b)
                .collect()
        })
        .collect();
    SimSet {
        names,
        reference_from_board: poses,
        observations,
        flipped: relative,
    }
}
