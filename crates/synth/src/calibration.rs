//! Calibration sets: the heated hollow chessboard (paper §1.1) seen by all three cameras.
//!
//! The board is a steel plate with `squares_x` x `squares_y` squares of `square` metres, every
//! other square cut out (the top-left square is steel), with black paper `paper_gap` behind the
//! plate and a heater behind the paper. In the colour and IR images the bright steel stands
//! against the dark paper seen through the holes; in the thermal image the holes show the warm
//! paper (33 °C) and the steel is near room temperature (25 °C), so in temperature the pattern is
//! inverted with respect to the visible one (with the default black-hot mapping hot is dark, so
//! the grey pattern has the visible polarity; with `white_hot` the grey pattern is inverted too).
//!
//! The world frame is the depth camera's. A set holds two kinds of views, as a real calibration
//! session does:
//! - **synchronous** views (`000.png`, ...; [`CalibrationConfig::views`]): the board 0.75–1.25 m
//!   in front of the narrow thermal camera, tilted up to ±29° about each axis and rolled up to
//!   ±20°, so the whole plate is inside all three images. They give the extrinsics. Because the
//!   thermal camera sees only 28x21°, the board sits in the central part of the wide IR and
//!   colour images, which pins their focal lengths, principal points and distortion down poorly;
//! - **per-camera** views (`ir_000.png`, `rgb_000.png`, `thermal_000.png`;
//!   [`CalibrationConfig::solo_views`] per camera): the board waved in front of one camera alone,
//!   so only that camera's image is written. The board centre is stratified over a 3x3 grid of
//!   the image (so the plate reaches the corners and edges), the board spans 25–55% of the image
//!   width, is tilted 15–45° about a random axis in its plane from facing the camera and rolled
//!   up to ±30°. A camera's intrinsics come from all views that show it the board.
//!
//! The scene behind is a weakly textured room. The IR image is the Kinect's active IR
//! (albedo · cos θ / range²), 8-bit. Every camera is rendered anti-aliased
//! ([`RayTable::render_antialiased`], [`CalibrationConfig::antialias`]² samples on the pixels
//! along the board's edges and holes), then blurred and noised as in [`crate::sensor`].
//!
//! Output folder: `rgb/`, `ir/`, `thermal/`, `depth/` with one image per view and camera that
//! sees it (the IR views also write `depth/`), matching names across folders; `views.txt` (every
//! view's name: the synchronous ones first, then per camera ir, rgb, thermal); `board.yaml`
//! (geometry, OpenCV FileStorage YAML); `truth.yaml` (the true rig in the calibration file format
//! plus `board_poses`, an N x 7 matrix of `depth_from_board` as tx ty tz qx qy qz qw in
//! `views.txt` order); `views.json` (per view the pose, the cameras that show it, and the true
//! pixel positions of the inner corners in those cameras, OpenCV's corner order; empty for the
//! others).

use crate::output::{prepare_output, save_depth, save_gray, save_rgb};
use crate::render::{Channels, RayTable};
use crate::rng::{hash2, Rng};
use crate::scene::{BoardSpec, Light, Material, Object, ObjectClass, Scene, Shape};
use crate::sensor::{colour_image, ir_image, thermal_image, DepthModel, ThermalMapping};
use crate::texture::{palettes, Texture};
use crate::world::{pose_parts, scaled_rig, true_rig, RigChoice, DEFAULT_THERMAL_RANGE};
use crate::{Result, SynthError};
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use rayon::prelude::*;
use rdh_core::atomic::write_atomic;
use rdh_core::{PinholeCamera, Pose, Rig, ThermalPolarity};
use std::fmt::Write as _;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

/// What a calibration set is made of.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationConfig {
    /// Number of synchronous views (the board inside all three images).
    pub views: usize,
    /// Number of views of the board seen by one camera alone, per camera in [`CAMERAS`] order
    /// (ir, rgb, thermal).
    pub solo_views: [usize; 3],
    /// Anti-aliasing: samples per pixel side on the board's edges (1: one ray per pixel).
    pub antialias: usize,
    /// Seed.
    pub seed: u64,
    /// Image scale.
    pub scale: f64,
    /// Rig.
    pub rig: RigChoice,
    /// Thermal mapping range, °C.
    pub thermal_range: [f64; 2],
    /// Thermal polarity.
    pub polarity: ThermalPolarity,
    /// The board.
    pub board: BoardSpec,
    /// Temperature of the paper seen through the holes (heated), °C.
    pub heater_temperature: f64,
    /// Temperature of the steel plate, °C.
    pub plate_temperature: f64,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        CalibrationConfig {
            views: 40,
            solo_views: [120, 30, 120],
            antialias: 4,
            seed: 1,
            scale: 1.0,
            rig: RigChoice::Paper,
            thermal_range: DEFAULT_THERMAL_RANGE,
            polarity: ThermalPolarity::BlackHot,
            board: BoardSpec::default(),
            heater_temperature: 33.0,
            plate_temperature: 25.0,
        }
    }
}

/// The cameras of a calibration set, in the order of [`CalibrationWorld::shown`].
pub const CAMERAS: [&str; 3] = ["ir", "rgb", "thermal"];

/// One view of the board.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BoardView {
    /// Image file name (the same in every camera folder that has it).
    pub name: String,
    /// The cameras whose image of this view is written (names from [`CAMERAS`]).
    pub cameras: Vec<String>,
    /// Board pose in the depth camera frame: translation.
    pub t_depth_from_board: [f64; 3],
    /// Board pose in the depth camera frame: rotation (qx, qy, qz, qw).
    pub q_depth_from_board: [f64; 4],
    /// True inner-corner pixels in the colour image (OpenCV order, row by row; empty when the
    /// colour camera does not show this view).
    pub corners_rgb: Vec<[f64; 2]>,
    /// True inner-corner pixels in the IR (depth) image.
    pub corners_ir: Vec<[f64; 2]>,
    /// True inner-corner pixels in the thermal image.
    pub corners_thermal: Vec<[f64; 2]>,
}

/// The rendered images of one view (only the cameras that show it).
#[derive(Debug, Clone)]
pub struct ViewImages {
    /// Colour.
    pub rgb: Option<rdh_core::image::RgbImage>,
    /// Kinect IR.
    pub ir: Option<rdh_core::image::GrayImage>,
    /// Thermal.
    pub thermal: Option<rdh_core::image::GrayImage>,
    /// Depth (mm), with the IR image.
    pub depth: Option<rdh_core::image::DepthMmImage>,
}

/// A calibration scene: the rig (scaled), the board poses, the ray tables.
#[derive(Debug, Clone)]
pub struct CalibrationWorld {
    /// The configuration.
    pub config: CalibrationConfig,
    /// The true rig at the rendered scale.
    pub rig: Rig,
    /// `depth_from_board` per view: the synchronous views, then the per-camera views of ir,
    /// rgb and thermal.
    pub poses: Vec<Pose>,
    /// Per view, which cameras (in [`CAMERAS`] order) are rendered.
    pub shown: Vec<[bool; 3]>,
    /// Per view, its file name.
    pub names: Vec<String>,
    rays: [RayTable; 3],
}

fn project_all(
    cam: &PinholeCamera,
    cam_from_board: &Pose,
    pts: &[Point3<f64>],
) -> Option<Vec<Point2<f64>>> {
    pts.iter()
        .map(|p| cam.project(&(cam_from_board * p)))
        .collect()
}

impl CalibrationWorld {
    /// Sample the board poses and build the cameras.
    pub fn new(config: &CalibrationConfig) -> Result<CalibrationWorld> {
        if config.views == 0 || config.views > 10_000 {
            return Err(SynthError::Config(format!(
                "views {} must be in 1..=10000",
                config.views
            )));
        }
        if config.solo_views.iter().any(|n| *n > 10_000) {
            return Err(SynthError::Config(format!(
                "per-camera views {:?} must be at most 10000 each",
                config.solo_views
            )));
        }
        if !(1..=8).contains(&config.antialias) {
            return Err(SynthError::Config(format!(
                "anti-aliasing {} must be in 1..=8 samples per pixel side",
                config.antialias
            )));
        }
        if !(config.scale > 0.04 && config.scale <= 2.0) {
            return Err(SynthError::Config(format!(
                "scale {} must be in (0.04, 2]",
                config.scale
            )));
        }
        let rig = scaled_rig(
            &true_rig(config.rig, config.thermal_range, config.polarity),
            config.scale,
        );
        let thermal = rig
            .thermal
            .ok_or_else(|| SynthError::Config("the rig has no thermal camera".into()))?;
        let depth_from_thermal = thermal.thermal_from_depth.inverse();
        let depth_from_rgb = rig.rgb_from_depth.inverse();
        let b = config.board;
        let (x0, y0, x1, y1) = b.plate_rect();
        let plate = [
            Point3::new(x0, y0, 0.0),
            Point3::new(x1, y0, 0.0),
            Point3::new(x0, y1, 0.0),
            Point3::new(x1, y1, 0.0),
        ];
        let centre = Point3::new(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0);
        let mut rng = Rng::new(config.seed, 0x500);
        let mut poses = Vec::with_capacity(config.views);
        let cams: [(&PinholeCamera, Pose); 3] = [
            (&rig.depth, Pose::identity()),
            (&rig.rgb, depth_from_rgb),
            (&thermal.camera, depth_from_thermal),
        ];
        let mut tries = 0;
        while poses.len() < config.views {
            tries += 1;
            if tries > 200 * config.views + 1000 {
                return Err(SynthError::Config(
                    "cannot place the board inside all three views".into(),
                ));
            }
            let dist = rng.range(0.75, 1.25);
            let lateral =
                Vector3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), 0.0) * (0.12 * dist);
            let centre_in_thermal = Point3::new(lateral.x, lateral.y, dist);
            let centre_in_depth = depth_from_thermal * centre_in_thermal;
            let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rng.range(-0.35, 0.35))
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), rng.range(-0.5, 0.5))
                * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), rng.range(-0.5, 0.5));
            let t = centre_in_depth.coords - rot * centre.coords;
            let depth_from_board = Isometry3::from_parts(Translation3::from(t), rot);
            let normal = rot * Vector3::z();
            let fits = cams.iter().all(|(cam, depth_from_cam)| {
                let cam_from_board = depth_from_cam.inverse() * depth_from_board;
                let margin = 0.03 * cam.width as f64;
                let inside = project_all(cam, &cam_from_board, &plate).is_some_and(|px| {
                    px.iter().all(|p| {
                        p.x > margin
                            && p.y > margin
                            && p.x < cam.width as f64 - margin
                            && p.y < cam.height as f64 - margin
                    })
                });
                // Seen from the front at less than 60° incidence.
                let c = cam_from_board * centre;
                let n_cam = depth_from_cam.inverse().rotation * normal;
                inside && n_cam.dot(&c.coords.normalize()) > 0.5
            });
            if fits {
                poses.push(depth_from_board);
            }
        }
        let mut shown = vec![[true; 3]; poses.len()];
        let mut names: Vec<String> = (0..poses.len()).map(view_name).collect();
        let mut rng = Rng::new(config.seed, 0x510);
        for (c, (cam, depth_from_cam)) in cams.iter().enumerate() {
            for k in 0..config.solo_views[c] {
                let mut tries = 0;
                let pose = loop {
                    tries += 1;
                    if tries > 2000 {
                        return Err(SynthError::Config(format!(
                            "cannot place the board inside the {} view",
                            CAMERAS[c]
                        )));
                    }
                    // Boards too big to fit where they were aimed shrink with the tries.
                    let shrink = 0.995f64.powi(tries);
                    if let Some(p) = solo_pose(&mut rng, cam, depth_from_cam, &b, k, shrink) {
                        break p;
                    }
                };
                poses.push(pose);
                let mut s = [false; 3];
                s[c] = true;
                shown.push(s);
                names.push(format!("{}_{k:03}.png", CAMERAS[c]));
            }
        }
        let rays = [
            RayTable::new(&rig.depth),
            RayTable::new(&rig.rgb),
            RayTable::new(&thermal.camera),
        ];
        Ok(CalibrationWorld {
            config: *config,
            rig,
            poses,
            shown,
            names,
            rays,
        })
    }

    /// The scene of view `i` (world = depth camera frame).
    pub fn scene(&self, i: usize) -> Scene {
        let c = &self.config;
        let b = c.board;
        let pose = self.poses[i];
        let mut rng = Rng::new(c.seed, 0x600);
        let mut objects = Vec::new();
        // A weakly textured room around the rig (camera frame: x right, y down, z forward).
        let wall = Material {
            texture: Texture {
                seed: rng.next_u64(),
                base: [0.4, 0.39, 0.37],
                palette: palettes::WALL,
                contrast: 0.12,
                scales: [1.0, 0.4, 0.15],
                density: 0.6,
            },
            temperature: 22.0,
            temp_variation: 0.3,
            ir_gain: 1.0,
        };
        objects.push(Object {
            shape: Shape::Room {
                min: Point3::new(-2.5, -1.4, -1.0),
                max: Point3::new(2.5, 1.3, 3.2),
            },
            material: wall,
            class: ObjectClass::Static,
        });
        let mut steel = Material::new(
            Texture {
                seed: rng.next_u64(),
                base: [0.72, 0.73, 0.75],
                palette: [
                    [0.68, 0.69, 0.71],
                    [0.76, 0.77, 0.79],
                    [0.7, 0.7, 0.72],
                    [0.74, 0.75, 0.77],
                ],
                contrast: 0.5,
                scales: [0.05, 0.02, 0.006],
                density: 0.5,
            },
            c.plate_temperature,
        );
        steel.temp_variation = 0.1;
        steel.ir_gain = 1.1;
        objects.push(Object {
            shape: Shape::Board {
                world_from_board: pose,
                board: b,
            },
            material: steel,
            class: ObjectClass::Board,
        });
        let (x0, y0, x1, y1) = b.pattern_rect();
        let mut paper = Material::new(Texture::plain([0.035, 0.035, 0.04]), c.heater_temperature);
        paper.temp_variation = 0.2;
        paper.ir_gain = 1.0;
        let paper_centre = Point3::new(0.5 * (x0 + x1), 0.5 * (y0 + y1), b.paper_gap + 0.0005);
        objects.push(Object {
            shape: Shape::Cuboid {
                world_from_local: pose
                    * Isometry3::translation(paper_centre.x, paper_centre.y, paper_centre.z),
                half: Vector3::new(0.5 * (x1 - x0) + 0.008, 0.5 * (y1 - y0) + 0.008, 0.0005),
            },
            material: paper,
            class: ObjectClass::Board,
        });
        let lights = vec![
            Light {
                direction: Vector3::new(0.2, -0.6, -1.0).normalize(),
                power: 0.5,
            },
            Light {
                direction: Vector3::new(-0.5, -0.3, -1.0).normalize(),
                power: 0.3,
            },
        ];
        Scene::new(objects, lights, 0.45)
    }

    /// Render view `i` in the cameras that show it.
    pub fn render(&self, i: usize) -> ViewImages {
        let scene = self.scene(i);
        let thermal = self
            .rig
            .thermal
            .unwrap_or_else(|| unreachable_thermal(&self.rig));
        let key = hash2(self.config.seed ^ 0xCA11, i as u64);
        let mapping = ThermalMapping {
            polarity: thermal.polarity,
            temp_min: thermal.temp_min,
            temp_max: thermal.temp_max,
        };
        let s = self.config.scale;
        let aa = self.config.antialias;
        let [show_ir, show_rgb, show_thermal] = self.shown[i];
        let d = show_ir
            .then(|| self.rays[0].render_antialiased(&scene, &Pose::identity(), Channels::ALL, aa));
        let c = show_rgb.then(|| {
            self.rays[1].render_antialiased(
                &scene,
                &self.rig.rgb_from_depth.inverse(),
                Channels::COLOUR,
                aa,
            )
        });
        let t = show_thermal.then(|| {
            self.rays[2].render_antialiased(
                &scene,
                &thermal.thermal_from_depth.inverse(),
                Channels::THERMAL,
                aa,
            )
        });
        ViewImages {
            rgb: c.map(|c| colour_image(&c, key, true)),
            ir: d.as_ref().map(|d| ir_image(d, 1.0, 0.7 * s.max(0.5), key)),
            thermal: t.map(|t| thermal_image(&t, &mapping, 1.5 * s, 0.05, key)),
            depth: d.map(|d| DepthModel::default().apply(&d, key)),
        }
    }

    /// The true corner pixels of view `i` and its record.
    pub fn view(&self, i: usize) -> BoardView {
        let pts = self.config.board.corner_points();
        let pose = self.poses[i];
        let shown = self.shown[i];
        let px = |c: usize, cam: &PinholeCamera, cam_from_depth: &Pose| -> Vec<[f64; 2]> {
            if !shown[c] {
                return Vec::new();
            }
            pts.iter()
                .filter_map(|p| cam.project(&(cam_from_depth * pose * p)))
                .map(|q| [q.x, q.y])
                .collect()
        };
        let thermal = self
            .rig
            .thermal
            .unwrap_or_else(|| unreachable_thermal(&self.rig));
        let (t, q) = pose_parts(&pose);
        BoardView {
            name: self.names[i].clone(),
            cameras: (0..3)
                .filter(|&c| shown[c])
                .map(|c| CAMERAS[c].to_string())
                .collect(),
            t_depth_from_board: t,
            q_depth_from_board: q,
            corners_rgb: px(1, &self.rig.rgb, &self.rig.rgb_from_depth),
            corners_ir: px(0, &self.rig.depth, &Pose::identity()),
            corners_thermal: px(2, &thermal.camera, &thermal.thermal_from_depth),
        }
    }
}

// The rig always has a thermal camera (checked in `new`); this keeps the code panic-free.
fn unreachable_thermal(rig: &Rig) -> rdh_core::ThermalCamera {
    rdh_core::ThermalCamera {
        camera: rig.depth,
        thermal_from_depth: Pose::identity(),
        polarity: ThermalPolarity::BlackHot,
        temp_min: 0.0,
        temp_max: 1.0,
        encoding: rdh_core::ThermalEncoding::Agc8,
    }
}

/// A pose of the board seen by one camera alone, for its intrinsics: the board centre in cell
/// `slot % 9` of a 3x3 grid over the image, spanning 25–55% of the image width, tilted 15–45°
/// from facing the camera about a random axis in its plane, rolled up to ±30°; `None` when the
/// plate does not fit inside the image (2% margin) or is seen at more than 60° incidence.
fn solo_pose(
    rng: &mut Rng,
    cam: &PinholeCamera,
    depth_from_cam: &Pose,
    b: &BoardSpec,
    slot: usize,
    shrink: f64,
) -> Option<Pose> {
    let (x0, y0, x1, y1) = b.plate_rect();
    let centre = Point3::new(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0);
    let (w, h) = (cam.width as f64, cam.height as f64);
    let cell = slot % 9;
    let target = Point2::new(
        ((cell % 3) as f64 + rng.uniform()) / 3.0 * w,
        ((cell / 3) as f64 + rng.uniform()) / 3.0 * h,
    );
    let span = shrink * rng.range(0.3, 0.7);
    let z = cam.fx * (x1 - x0) / (span * w);
    let ray = cam.normalized(&target)?;
    let centre_in_cam = Point3::new(ray.x * z, ray.y * z, z);
    let facing = UnitQuaternion::rotation_between(&Vector3::z(), &centre_in_cam.coords)?;
    let phi = rng.range(0.0, std::f64::consts::TAU);
    let axis = nalgebra::Unit::new_normalize(Vector3::new(phi.cos(), phi.sin(), 0.0));
    let tilt = UnitQuaternion::from_axis_angle(&axis, rng.range(0.35, 0.8));
    let roll = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), rng.range(-0.52, 0.52));
    let rot = facing * tilt * roll;
    let t = centre_in_cam.coords - rot * centre.coords;
    let cam_from_board = Isometry3::from_parts(Translation3::from(t), rot);
    // The plate's outline (distortion bends its edges) and the inner corners.
    let n = 8;
    let mut pts = b.corner_points();
    for k in 0..=n {
        let f = k as f64 / n as f64;
        let (x, y) = (x0 + f * (x1 - x0), y0 + f * (y1 - y0));
        pts.extend([
            Point3::new(x, y0, 0.0),
            Point3::new(x, y1, 0.0),
            Point3::new(x0, y, 0.0),
            Point3::new(x1, y, 0.0),
        ]);
    }
    let margin = 0.01 * w;
    let inside = project_all(cam, &cam_from_board, &pts)?
        .iter()
        .all(|p| p.x > margin && p.y > margin && p.x < w - margin && p.y < h - margin);
    let n_cam = rot * Vector3::z();
    let c = cam_from_board * centre;
    (inside && n_cam.dot(&c.coords.normalize()) > 0.5).then(|| depth_from_cam * cam_from_board)
}

/// The file name of synchronous view `i`.
pub fn view_name(i: usize) -> String {
    format!("{i:03}.png")
}

/// The text of `board.yaml`.
pub fn board_yaml(b: &BoardSpec) -> String {
    let (nx, ny) = b.inner_corners();
    let mut s = String::from("%YAML:1.0\n---\n");
    let _ = writeln!(s, "# heated hollow chessboard: steel plate, every other square cut out (top-left square steel)");
    let _ = writeln!(s, "# board frame: origin at the first inner corner, x along the squares_x direction, y along squares_y, z into the board");
    let _ = writeln!(s, "squares_x: {}", b.squares_x);
    let _ = writeln!(s, "squares_y: {}", b.squares_y);
    let _ = writeln!(s, "inner_corners_x: {nx}");
    let _ = writeln!(s, "inner_corners_y: {ny}");
    let _ = writeln!(s, "square_size: {:?}", b.square);
    let _ = writeln!(s, "plate_margin: {:?}", b.margin);
    let _ = writeln!(s, "paper_gap: {:?}", b.paper_gap);
    s
}

/// Render and write a calibration set.
pub fn write_calibration_set(
    config: &CalibrationConfig,
    out: &Path,
    overwrite: bool,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<BoardView>> {
    let world = CalibrationWorld::new(config)?;
    prepare_output(
        out,
        &["rgb", "ir", "thermal", "depth"],
        &["views.txt", "board.yaml", "truth.yaml", "views.json"],
        overwrite,
    )?;
    let done = AtomicUsize::new(0);
    let n = world.poses.len();
    (0..n).into_par_iter().try_for_each(|i| -> Result<()> {
        let im = world.render(i);
        let name = &world.names[i];
        if let Some(rgb) = &im.rgb {
            save_rgb(&out.join("rgb").join(name), rgb)?;
        }
        if let Some(ir) = &im.ir {
            save_gray(&out.join("ir").join(name), ir)?;
        }
        if let Some(thermal) = &im.thermal {
            save_gray(&out.join("thermal").join(name), thermal)?;
        }
        if let Some(depth) = &im.depth {
            save_depth(&out.join("depth").join(name), depth)?;
        }
        progress(done.fetch_add(1, Ordering::Relaxed) + 1);
        Ok(())
    })?;
    let views: Vec<BoardView> = (0..n).map(|i| world.view(i)).collect();
    let names: String = views.iter().map(|v| format!("{}\n", v.name)).collect();
    write_atomic(&out.join("views.txt"), names.as_bytes())?;
    write_atomic(
        &out.join("board.yaml"),
        board_yaml(&config.board).as_bytes(),
    )?;
    let mut truth = world.rig.to_yaml()?;
    if !truth.ends_with('\n') {
        truth.push('\n');
    }
    let _ = writeln!(
        truth,
        "# per view (views.txt order): depth_from_board as tx ty tz qx qy qz qw (metres)"
    );
    let _ = writeln!(
        truth,
        "board_poses: !!opencv-matrix\n   rows: {}\n   cols: 7\n   dt: d\n   data: [",
        views.len()
    );
    for (k, v) in views.iter().enumerate() {
        let vals: Vec<String> = v
            .t_depth_from_board
            .iter()
            .chain(&v.q_depth_from_board)
            .map(|x| format!("{x:?}"))
            .collect();
        let sep = if k + 1 == views.len() { " ]" } else { "," };
        let _ = writeln!(truth, "      {}{sep}", vals.join(", "));
    }
    let _ = writeln!(truth, "synth_seed: \"{}\"", config.seed);
    let _ = writeln!(truth, "synth_scale: {:?}", config.scale);
    let _ = writeln!(
        truth,
        "synth_heater_temperature: {:?}",
        config.heater_temperature
    );
    let _ = writeln!(
        truth,
        "synth_plate_temperature: {:?}",
        config.plate_temperature
    );
    write_atomic(&out.join("truth.yaml"), truth.as_bytes())?;
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "board": config.board,
        "views": views,
    }))
    .map_err(|e| SynthError::Output {
        path: out.join("views.json"),
        message: e.to_string(),
    })?;
    write_atomic(&out.join("views.json"), (json + "\n").as_bytes())?;
    Ok(views)
}
