//! The whole calibration: detection in every image, intrinsics per camera, extrinsics from the
//! reference camera (the first; the IR/depth camera of a rig) to every other camera, and the
//! rig file.
//!
//! Steps (paper §1.1–1.3):
//! 1. [`detect_views`]: read each image (8-bit of any channel count, or 16-bit grey such as a
//!    Kinect IR frame, stretched to 8 bits), check that a camera's images share one size, find
//!    the complete board ([`crate::detect`]).
//! 2. [`calibrate`]: intrinsics per camera from its own views ([`crate::intrinsics`]); per
//!    other camera, the views both it and the reference saw: corner order made consistent
//!    ([`crate::extrinsics::resolve_flips`]), eq. 7–8 per view, robust combination, then the
//!    joint refinement with OpenCV's `stereoCalibrate` (intrinsics fixed).
//! 3. [`Calibration::to_rig`]: the calibration file's [`Rig`].
//!
//! A view whose board is not completely found in a camera is dropped for that camera (and for
//! the pairs it belongs to) and reported; a camera needs [`MIN_VIEWS`] views, and so does a pair.

use crate::board::Board;
use crate::detect::{detect_board, to_gray, DetectOptions, Detection, DetectionMethod};
use crate::error::{CalibError, Result};
use crate::extrinsics::{combine_robust, eq_7_8, refine_pair, resolve_flips};
use crate::input::ViewSet;
pub use crate::intrinsics::MIN_VIEWS;
use crate::intrinsics::{
    board_pose, calibrate_intrinsics, project_board, rms_between, IntrinsicsOptions,
};
use nalgebra::Point2;
use rdh_core::calibration::{Rig, ThermalCamera, ThermalPolarity};
use rdh_core::sequence::{read_depth_png, read_rgb};
use rdh_core::{CoreError, Image, PinholeCamera, Pose};
use std::path::{Path, PathBuf};

/// Settings of a calibration run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibOptions {
    /// The board.
    pub board: Board,
    /// Detection settings.
    pub detect: DetectOptions,
    /// Which intrinsic parameters are estimated (the same for every camera).
    pub intrinsics: IntrinsicsOptions,
}

impl Default for CalibOptions {
    fn default() -> Self {
        CalibOptions {
            board: Board::paper(),
            detect: DetectOptions::default(),
            intrinsics: IntrinsicsOptions::default(),
        }
    }
}

/// What one camera saw in one view.
#[derive(Debug, Clone, PartialEq)]
pub enum Observation {
    /// The camera has no image of this view.
    Missing,
    /// The image does not show the complete board.
    NotFound,
    /// The complete board.
    Found(Detection),
}

/// One camera's observations of every view.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraObservations {
    /// The camera's name.
    pub name: String,
    /// Image size (width, height).
    pub size: (usize, usize),
    /// Per view, the image file (none for synthetic corners).
    pub files: Vec<Option<PathBuf>>,
    /// Per view, what was seen.
    pub views: Vec<Observation>,
    /// Intrinsics known from elsewhere (e.g. a per-camera calibration): kept fixed, only the
    /// board poses are estimated (`solvePnP`). `None`: calibrate them.
    pub known: Option<PinholeCamera>,
}

/// Progress of the detection.
#[derive(Debug, Clone, Copy)]
pub struct Progress<'a> {
    /// Images processed so far.
    pub done: usize,
    /// Images in all.
    pub total: usize,
    /// The camera of the image just processed.
    pub camera: &'a str,
    /// Its view.
    pub view: &'a str,
}

/// Read an image as 8-bit grey: 8-bit images of any channel count, or 16-bit grey PNGs
/// (a Kinect IR frame) mapped from their 0.5th..99.5th percentile of non-zero values to 0..255.
pub fn read_gray(path: &Path) -> Result<Image<u8>> {
    match read_rgb(path) {
        Ok(rgb) => to_gray(&rgb),
        Err(CoreError::PixelFormat {
            bits_per_channel: 16,
            ..
        }) => {
            let deep = read_depth_png(path)?;
            let mut values: Vec<u16> = deep.data.iter().copied().filter(|v| *v > 0).collect();
            values.sort_unstable();
            let at = |q: f64| {
                values
                    .get(((values.len().saturating_sub(1)) as f64 * q).round() as usize)
                    .copied()
                    .unwrap_or(0) as f64
            };
            let (lo, hi) = (at(0.005), at(0.995));
            let scale = if hi > lo { 255.0 / (hi - lo) } else { 0.0 };
            let data = deep
                .data
                .iter()
                .map(|v| ((*v as f64 - lo) * scale).round().clamp(0.0, 255.0) as u8)
                .collect();
            Ok(Image::from_vec(deep.width, deep.height, 1, data)?)
        }
        Err(e) => Err(e.into()),
    }
}

/// Read every image of the view set and find the board in it.
pub fn detect_views(
    set: &ViewSet,
    options: &CalibOptions,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Vec<CameraObservations>> {
    let total: usize = set
        .cameras
        .iter()
        .map(|(_, f)| f.iter().filter(|p| p.is_some()).count())
        .sum();
    let mut done = 0;
    let mut out = Vec::new();
    for (name, files) in &set.cameras {
        let mut first: Option<(PathBuf, (usize, usize))> = None;
        let mut views = Vec::new();
        for (view, file) in set.names.iter().zip(files) {
            let Some(path) = file else {
                views.push(Observation::Missing);
                continue;
            };
            let gray = read_gray(path)?;
            match &first {
                None => first = Some((path.clone(), gray.size())),
                Some((first_path, size)) if *size != gray.size() => {
                    return Err(CalibError::MismatchedImageSize {
                        camera: name.clone(),
                        first: first_path.clone(),
                        first_size: *size,
                        other: path.clone(),
                        other_size: gray.size(),
                    })
                }
                Some(_) => {}
            }
            views.push(
                match detect_board(&gray, &options.board, &options.detect)? {
                    Some(d) => Observation::Found(d),
                    None => Observation::NotFound,
                },
            );
            done += 1;
            progress(&Progress {
                done,
                total,
                camera: name,
                view,
            });
        }
        let size = first.map(|(_, s)| s).unwrap_or((0, 0));
        out.push(CameraObservations {
            name: name.clone(),
            size,
            files: files.clone(),
            views,
            known: None,
        });
    }
    Ok(out)
}

/// Why a view is not used by a camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewState {
    /// Used for the camera's calibration.
    Used,
    /// No image of this view.
    Missing,
    /// The board was not completely found.
    NotFound,
}

/// One camera's result for one view.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraView {
    /// The image, if any.
    pub file: Option<PathBuf>,
    /// Used, missing or not found.
    pub state: ViewState,
    /// How the board was found.
    pub method: Option<DetectionMethod>,
    /// The corners (in the order consistent with the reference camera), pixels.
    pub corners: Option<Vec<Point2<f64>>>,
    /// The board pose from this camera's calibration.
    pub cam_from_board: Option<Pose>,
    /// RMS reprojection error of the view in this camera's calibration, pixels.
    pub rms: Option<f64>,
    /// The detector's corner order was reversed to agree with the reference camera.
    pub flipped: bool,
}

/// One calibrated camera.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraResult {
    /// The camera's name.
    pub name: String,
    /// Intrinsics, distortion, size.
    pub camera: PinholeCamera,
    /// RMS reprojection error over its views, pixels.
    pub rms: f64,
    /// Standard deviations of fx, fy, cx, cy (OpenCV's estimate), pixels (0 when given).
    pub std_dev: [f64; 4],
    /// The intrinsics were given, not calibrated.
    pub given: bool,
    /// Per view.
    pub views: Vec<CameraView>,
}

impl CameraResult {
    /// Views used.
    pub fn used(&self) -> usize {
        self.views
            .iter()
            .filter(|v| v.state == ViewState::Used)
            .count()
    }
}

/// The extrinsics from the reference camera to one other camera.
#[derive(Debug, Clone, PartialEq)]
pub struct PairResult {
    /// Index of the reference camera in [`Calibration::cameras`].
    pub reference: usize,
    /// Index of the other camera.
    pub camera: usize,
    /// `reference->camera`.
    pub name: String,
    /// Per view: the eq. 7–8 estimate, for views both cameras saw.
    pub per_view: Vec<Option<Pose>>,
    /// Per view: used for the combination and refinement (false when not seen by both, or
    /// rejected as an outlier).
    pub inlier: Vec<bool>,
    /// The robust combination of the per-view estimates.
    pub combined: Pose,
    /// After the joint refinement: `camera_from_reference`.
    pub refined: Pose,
    /// RMS reprojection error of the refinement over both cameras, pixels.
    pub rms: f64,
    /// Per view used: RMS of the refinement in the reference camera and in this camera.
    pub per_view_rms: Vec<Option<[f64; 2]>>,
}

impl PairResult {
    /// Views shared by both cameras.
    pub fn shared(&self) -> usize {
        self.per_view.iter().filter(|p| p.is_some()).count()
    }

    /// Shared views rejected as outliers.
    pub fn rejected(&self) -> Vec<usize> {
        (0..self.per_view.len())
            .filter(|&v| self.per_view[v].is_some() && !self.inlier[v])
            .collect()
    }
}

/// A complete calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// The board.
    pub board: Board,
    /// The views' names.
    pub view_names: Vec<String>,
    /// Every camera; the first is the reference.
    pub cameras: Vec<CameraResult>,
    /// The reference camera to every other camera.
    pub pairs: Vec<PairResult>,
    /// Things worth a look that did not stop the calibration.
    pub warnings: Vec<String>,
}

/// The thermal camera's grey-value mapping for the rig file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalSettings {
    /// Polarity (default black-hot, the paper's).
    pub polarity: ThermalPolarity,
    /// °C at the cold end (default 20).
    pub temp_min: f64,
    /// °C at the hot end (default 45).
    pub temp_max: f64,
}

impl Default for ThermalSettings {
    fn default() -> Self {
        ThermalSettings {
            polarity: ThermalPolarity::BlackHot,
            temp_min: 20.0,
            temp_max: 45.0,
        }
    }
}

fn dropped_detail(names: &[String], views: &[Observation]) -> String {
    let dropped: Vec<&str> = names
        .iter()
        .zip(views)
        .filter(|(_, v)| matches!(v, Observation::NotFound))
        .map(|(n, _)| n.as_str())
        .collect();
    if dropped.is_empty() {
        String::new()
    } else {
        format!(
            " (board not completely found in view{} {})",
            if dropped.len() == 1 { "" } else { "s" },
            dropped.join(", ")
        )
    }
}

/// Board poses and reprojection errors of views seen by a camera of known intrinsics.
fn poses_with_known_intrinsics(
    board: &Board,
    camera: &PinholeCamera,
    views: &[&[Point2<f64>]],
) -> Result<crate::intrinsics::Intrinsics> {
    let mut cam_from_board = Vec::new();
    let mut per_view_rms = Vec::new();
    let mut total = 0.0;
    for corners in views {
        let pose = board_pose(board, camera, corners)?;
        let rms = rms_between(corners, &project_board(board, camera, &pose)?);
        total += rms * rms;
        cam_from_board.push(pose);
        per_view_rms.push(rms);
    }
    Ok(crate::intrinsics::Intrinsics {
        camera: *camera,
        rms: (total / views.len().max(1) as f64).sqrt(),
        std_dev: [0.0; 4],
        per_view_rms,
        cam_from_board,
    })
}

/// Calibrate every camera and the extrinsics from the first camera to every other one.
/// Cameras with [`CameraObservations::known`] intrinsics keep them.
pub fn calibrate(
    view_names: &[String],
    observations: &[CameraObservations],
    options: &CalibOptions,
) -> Result<Calibration> {
    let board = &options.board;
    if observations.is_empty() {
        return Err(CalibError::Invalid("no cameras to calibrate".into()));
    }
    let n_views = view_names.len();
    if let Some(o) = observations
        .iter()
        .find(|o| o.views.len() != n_views || o.files.len() != n_views)
    {
        return Err(CalibError::Invalid(format!(
            "{}: {} observations and {} files for {n_views} views",
            o.name,
            o.views.len(),
            o.files.len()
        )));
    }
    let mut cameras = observations
        .iter()
        .map(|obs| calibrate_camera(view_names, obs, options))
        .collect::<Result<Vec<_>>>()?;
    let mut pairs = Vec::new();
    let mut warnings = Vec::new();
    for x in 1..cameras.len() {
        pairs.push(calibrate_pair(
            board,
            n_views,
            &mut cameras,
            x,
            &mut warnings,
        )?);
    }
    Ok(Calibration {
        board: *board,
        view_names: view_names.to_vec(),
        cameras,
        pairs,
        warnings,
    })
}

/// One camera's intrinsics (or its given ones) and board poses, with the state of every view.
fn calibrate_camera(
    view_names: &[String],
    obs: &CameraObservations,
    options: &CalibOptions,
) -> Result<CameraResult> {
    let board = &options.board;
    let n_views = view_names.len();
    let used: Vec<usize> = (0..n_views)
        .filter(|&v| matches!(obs.views[v], Observation::Found(_)))
        .collect();
    let images = obs
        .views
        .iter()
        .filter(|v| !matches!(v, Observation::Missing))
        .count();
    if used.is_empty() {
        return Err(CalibError::NoBoardFound {
            camera: obs.name.clone(),
            cols: board.cols,
            rows: board.rows,
            images,
        });
    }
    if used.len() < MIN_VIEWS {
        return Err(CalibError::NotEnoughViews {
            what: obs.name.clone(),
            usable: used.len(),
            needed: MIN_VIEWS,
            detail: dropped_detail(view_names, &obs.views),
        });
    }
    let corner_lists: Vec<&[Point2<f64>]> = used
        .iter()
        .filter_map(|&v| match &obs.views[v] {
            Observation::Found(d) => Some(d.corners.as_slice()),
            _ => None,
        })
        .collect();
    let intr = match &obs.known {
        None => calibrate_intrinsics(
            &obs.name,
            board,
            &corner_lists,
            obs.size,
            &options.intrinsics,
        )?,
        Some(camera) => {
            if (camera.width, camera.height) != obs.size {
                return Err(CalibError::Invalid(format!(
                    "{}: the given intrinsics are for {}x{} images, the images are {}x{}",
                    obs.name, camera.width, camera.height, obs.size.0, obs.size.1
                )));
            }
            poses_with_known_intrinsics(board, camera, &corner_lists)?
        }
    };
    let mut views: Vec<CameraView> = obs
        .views
        .iter()
        .zip(&obs.files)
        .map(|(o, f)| CameraView {
            file: f.clone(),
            state: match o {
                Observation::Missing => ViewState::Missing,
                Observation::NotFound => ViewState::NotFound,
                Observation::Found(_) => ViewState::Used,
            },
            method: match o {
                Observation::Found(d) => Some(d.method),
                _ => None,
            },
            corners: match o {
                Observation::Found(d) => Some(d.corners.clone()),
                _ => None,
            },
            cam_from_board: None,
            rms: None,
            flipped: false,
        })
        .collect();
    for (k, &v) in used.iter().enumerate() {
        views[v].cam_from_board = Some(intr.cam_from_board[k]);
        views[v].rms = intr.per_view_rms.get(k).copied();
    }
    Ok(CameraResult {
        name: obs.name.clone(),
        camera: intr.camera,
        rms: intr.rms,
        std_dev: intr.std_dev,
        given: obs.known.is_some(),
        views,
    })
}

/// The extrinsics from camera 0 to camera `x`: eq. 7-8 per shared view, a robust combination,
/// then the joint refinement; the board's 180° ambiguity is resolved on `cameras[x]`'s views.
fn calibrate_pair(
    board: &Board,
    n_views: usize,
    cameras: &mut [CameraResult],
    x: usize,
    warnings: &mut Vec<String>,
) -> Result<PairResult> {
    let pair_name = format!("{}->{}", cameras[0].name, cameras[x].name);
    let shared: Vec<usize> = (0..n_views)
        .filter(|&v| {
            cameras[0].views[v].state == ViewState::Used
                && cameras[x].views[v].state == ViewState::Used
        })
        .collect();
    if shared.len() < MIN_VIEWS {
        return Err(CalibError::NotEnoughViews {
            what: format!("{pair_name} (views with the complete board in both cameras)"),
            usable: shared.len(),
            needed: MIN_VIEWS,
            detail: String::new(),
        });
    }
    let pose_of = |c: &CameraResult, v: usize| c.views[v].cam_from_board.unwrap_or_default();
    let ref_poses: Vec<Pose> = shared.iter().map(|&v| pose_of(&cameras[0], v)).collect();
    let x_poses: Vec<Pose> = shared.iter().map(|&v| pose_of(&cameras[x], v)).collect();
    let flips = resolve_flips(board, &ref_poses, &x_poses);
    for (&v, flip) in shared.iter().zip(&flips) {
        if *flip {
            let view = &mut cameras[x].views[v];
            view.flipped = true;
            view.corners = view.corners.as_ref().map(|c| board.reversed(c));
            view.cam_from_board = view.cam_from_board.map(|p| p * board.flip());
        }
    }
    let mut per_view = vec![None; n_views];
    let estimates: Vec<Pose> = shared
        .iter()
        .map(|&v| eq_7_8(&pose_of(&cameras[0], v), &pose_of(&cameras[x], v)))
        .collect();
    for (&v, e) in shared.iter().zip(&estimates) {
        per_view[v] = Some(*e);
    }
    let combined = combine_robust(&pair_name, &estimates)?;
    let mut inlier = vec![false; n_views];
    let used: Vec<usize> = shared
        .iter()
        .zip(&combined.inlier)
        .filter(|(_, k)| **k)
        .map(|(v, _)| *v)
        .collect();
    for &v in &used {
        inlier[v] = true;
    }
    let corners_of = |c: &CameraResult, v: usize| -> Vec<Point2<f64>> {
        c.views[v].corners.clone().unwrap_or_default()
    };
    let ref_corners: Vec<Vec<Point2<f64>>> =
        used.iter().map(|&v| corners_of(&cameras[0], v)).collect();
    let x_corners: Vec<Vec<Point2<f64>>> =
        used.iter().map(|&v| corners_of(&cameras[x], v)).collect();
    let refined = refine_pair(
        board,
        &cameras[0].camera,
        &cameras[x].camera,
        &ref_corners.iter().map(Vec::as_slice).collect::<Vec<_>>(),
        &x_corners.iter().map(Vec::as_slice).collect::<Vec<_>>(),
        &combined.pose,
    )?;
    let mut per_view_rms = vec![None; n_views];
    for (&v, e) in used.iter().zip(&refined.per_view_rms) {
        per_view_rms[v] = Some(*e);
    }
    let moved_deg = crate::extrinsics::rotation_difference_deg(&refined.pose, &combined.pose);
    let moved_m = (refined.pose.translation.vector - combined.pose.translation.vector).norm();
    if moved_deg > 2.0 || moved_m > 0.02 {
        warnings.push(format!(
            "{pair_name}: the refinement moved the eq. 7-8 estimate by {moved_deg:.2}° and {:.1} mm",
            1000.0 * moved_m
        ));
    }
    let rejected = shared.len() - used.len();
    if rejected > 0 {
        warnings.push(format!(
            "{pair_name}: {rejected} of {} shared views rejected as outliers",
            shared.len()
        ));
    }
    Ok(PairResult {
        reference: 0,
        camera: x,
        name: pair_name,
        per_view,
        inlier,
        combined: combined.pose,
        refined: refined.pose,
        rms: refined.rms,
        per_view_rms,
    })
}

impl Calibration {
    /// The camera of a name.
    pub fn camera(&self, name: &str) -> Option<&CameraResult> {
        self.cameras.iter().find(|c| c.name == name)
    }

    /// The pair from the reference camera to the camera of a name.
    pub fn pair(&self, camera: &str) -> Option<&PairResult> {
        self.pairs
            .iter()
            .find(|p| self.cameras[p.camera].name == camera)
    }

    /// The rig file's content: the reference camera must be `depth`, the depth (IR) camera.
    pub fn to_rig(
        &self,
        depth: &str,
        rgb: &str,
        thermal: Option<(&str, ThermalSettings)>,
        depth_factor: f64,
    ) -> Result<Rig> {
        if self.cameras.first().map(|c| c.name.as_str()) != Some(depth) {
            return Err(CalibError::Invalid(format!(
                "the rig's reference must be the depth camera `{depth}`"
            )));
        }
        let missing = |n: &str| CalibError::Invalid(format!("no calibrated camera `{n}`"));
        let rgb_pair = self.pair(rgb).ok_or_else(|| missing(rgb))?;
        let thermal = match thermal {
            None => None,
            Some((name, settings)) => {
                let pair = self.pair(name).ok_or_else(|| missing(name))?;
                Some(ThermalCamera {
                    camera: self.cameras[pair.camera].camera,
                    thermal_from_depth: pair.refined,
                    polarity: settings.polarity,
                    temp_min: settings.temp_min,
                    temp_max: settings.temp_max,
                    encoding: rdh_core::ThermalEncoding::Agc8,
                })
            }
        };
        Ok(Rig {
            depth: self.cameras[0].camera,
            depth_factor,
            rgb: self.cameras[rgb_pair.camera].camera,
            rgb_from_depth: rgb_pair.refined,
            thermal,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{generate, SimOptions, SimRig, SimSet};

    fn errors(got: &Pose, want: &Pose) -> (f64, f64) {
        (
            1000.0 * (got.translation.vector - want.translation.vector).norm(),
            got.rotation.angle_to(&want.rotation).to_degrees(),
        )
    }

    /// The paper's rig; three times as many views aimed at the narrow thermal camera as at
    /// each of the others (its principal point is the hardest parameter to pin down).
    fn paper_options() -> SimOptions {
        SimOptions {
            aim_weights: vec![1.0, 1.0, 3.0],
            ..Default::default()
        }
    }

    fn paper_set(options: &SimOptions) -> (SimRig, SimSet) {
        let rig = SimRig::paper();
        let set = generate(&rig, &Board::paper(), options);
        (rig, set)
    }

    #[test]
    fn recovers_the_paper_rig_from_noisy_synthetic_corners() {
        // 0.05 px corner noise, a 180°-flipped corner order in 30% of the non-reference
        // detections.
        let (rig, set) = paper_set(&paper_options());
        let cal = calibrate(&set.names, &set.observations, &CalibOptions::default()).unwrap();
        for (c, cam) in cal.cameras.iter().enumerate() {
            let (k, t) = (&cam.camera, &rig.cameras[c]);
            let (dfx, dfy) = ((k.fx - t.fx) / t.fx, (k.fy - t.fy) / t.fy);
            let (dcx, dcy) = (k.cx - t.cx, k.cy - t.cy);
            eprintln!(
                "{}: {} views, fx {:+.3}% fy {:+.3}% cx {dcx:+.2} cy {dcy:+.2} px (OpenCV sd {:.2?}), RMS {:.3}",
                cam.name,
                cam.used(),
                100.0 * dfx,
                100.0 * dfy,
                cam.std_dev,
                cam.rms
            );
            assert!(
                dfx.abs() < 0.005 && dfy.abs() < 0.005,
                "{}: focal",
                cam.name
            );
            assert!(
                dcx.abs() < 2.0 && dcy.abs() < 2.0,
                "{}: principal point",
                cam.name
            );
            // The error is consistent with OpenCV's own uncertainty.
            assert!(
                dcx.abs() < 3.0 * cam.std_dev[2] + 0.05,
                "{}: cx vs sd",
                cam.name
            );
            assert!(
                dcy.abs() < 3.0 * cam.std_dev[3] + 0.05,
                "{}: cy vs sd",
                cam.name
            );
            assert!(cam.rms < 0.1, "{}: RMS {}", cam.name, cam.rms);
            assert!(cam.used() >= 20, "{}: {} views", cam.name, cam.used());
        }
        for p in &cal.pairs {
            let (dt, dr) = errors(&p.refined, &rig.from_reference[p.camera]);
            let (ct, cr) = errors(&p.combined, &rig.from_reference[p.camera]);
            eprintln!(
                "{}: refined {dt:.3} mm {dr:.4}°, eq. 7-8 {ct:.3} mm {cr:.4}°, RMS {:.3}, {} views",
                p.name,
                p.rms,
                p.shared()
            );
            assert!(dt < 3.0, "{}: translation off by {dt} mm", p.name);
            assert!(dr < 0.2, "{}: rotation off by {dr}°", p.name);
            assert!(p.rms < 0.5, "{}: RMS {}", p.name, p.rms);
            assert!(p.rejected().is_empty(), "{}: {:?}", p.name, p.rejected());
            // Every flipped view was found and undone.
            let mut flips = 0;
            for v in 0..set.names.len() {
                if p.per_view[v].is_some() {
                    assert_eq!(
                        cal.cameras[p.camera].views[v].flipped, set.flipped[p.camera][v],
                        "{} view {v}",
                        p.name
                    );
                    flips += set.flipped[p.camera][v] as usize;
                }
            }
            assert!(flips >= 5, "{}: only {flips} flipped views", p.name);
        }
        let rig_file = cal
            .to_rig(
                "ir",
                "rgb",
                Some(("thermal", ThermalSettings::default())),
                1000.0,
            )
            .unwrap();
        let thermal = rig_file.thermal.unwrap();
        assert_eq!(thermal.polarity, ThermalPolarity::BlackHot);
        assert_eq!((thermal.temp_min, thermal.temp_max), (20.0, 45.0));
        assert_eq!(rig_file.rgb, cal.cameras[1].camera);
        assert!(cal.to_rig("rgb", "ir", None, 1000.0).is_err());
        assert!(cal.to_rig("ir", "left", None, 1000.0).is_err());
    }

    #[test]
    fn noise_free_corners_give_the_truth() {
        let (rig, set) = paper_set(&SimOptions {
            noise_px: 0.0,
            views: 30,
            ..paper_options()
        });
        let cal = calibrate(&set.names, &set.observations, &CalibOptions::default()).unwrap();
        for (c, cam) in cal.cameras.iter().enumerate() {
            let (k, t) = (&cam.camera, &rig.cameras[c]);
            assert!(
                (k.fx - t.fx).abs() < 0.02 && (k.fy - t.fy).abs() < 0.02,
                "{}",
                cam.name
            );
            assert!(
                (k.cx - t.cx).abs() < 0.05 && (k.cy - t.cy).abs() < 0.05,
                "{}",
                cam.name
            );
            assert!(
                (k.distortion.k1 - t.distortion.k1).abs() < 1e-3,
                "{}",
                cam.name
            );
        }
        for p in &cal.pairs {
            let (dt, dr) = errors(&p.refined, &rig.from_reference[p.camera]);
            assert!(dt < 0.02 && dr < 0.001, "{}: {dt} mm {dr}°", p.name);
            // Eq. 7-8 per view is exact up to the f32 corner precision of OpenCV.
            let (ct, cr) = errors(&p.combined, &rig.from_reference[p.camera]);
            assert!(ct < 0.1 && cr < 0.005, "{}: eq. 7-8 {ct} mm {cr}°", p.name);
            assert!(p.rms < 1e-3, "{}: RMS {}", p.name, p.rms);
        }
    }

    #[test]
    fn too_few_views_and_no_board_are_named_errors() {
        let (_, set) = paper_set(&SimOptions {
            views: 24,
            ..paper_options()
        });
        let found = |o: &Observation| matches!(o, Observation::Found(_));
        let mut obs = set.observations.clone();
        // Keep only two views with the board in the thermal camera.
        let mut kept = 0;
        for v in obs[2].views.iter_mut() {
            if found(v) {
                kept += 1;
                if kept > 2 {
                    *v = Observation::NotFound;
                }
            }
        }
        let e = calibrate(&set.names, &obs, &CalibOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(
                "thermal: only 2 usable views, at least 3 are needed (board not completely found in views"
            ),
            "{e}"
        );
        for v in obs[2].views.iter_mut() {
            *v = Observation::NotFound;
        }
        let e = calibrate(&set.names, &obs, &CalibOptions::default())
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            format!(
                "thermal: the 6x3 board was not found in any of its {} images",
                set.names.len()
            )
        );
        // Enough views per camera, but only two with the board in both ir and rgb.
        let mut obs = set.observations.clone();
        let shared: Vec<usize> = (0..set.names.len())
            .filter(|&v| found(&obs[0].views[v]) && found(&obs[1].views[v]))
            .collect();
        assert!(shared.len() >= 8);
        for &v in &shared[2..5] {
            obs[0].views[v] = Observation::NotFound;
        }
        for &v in &shared[5..] {
            obs[1].views[v] = Observation::Missing;
        }
        let e = calibrate(&set.names, &obs[..2], &CalibOptions::default())
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "ir->rgb (views with the complete board in both cameras): only 2 usable views, at least 3 are needed"
        );
    }

    #[test]
    fn mismatched_image_sizes_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let ir = dir.path().join("ir");
        std::fs::create_dir(&ir).unwrap();
        rdh_core::sequence::write_gray_png(&ir.join("0.png"), &Image::new(64, 48, 1)).unwrap();
        rdh_core::sequence::write_gray_png(&ir.join("1.png"), &Image::new(64, 40, 1)).unwrap();
        let set =
            crate::input::match_by_name(&[crate::input::CameraSource::new("ir", &ir)]).unwrap();
        let e = detect_views(&set, &CalibOptions::default(), &mut |_| {})
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("ir: images differ in size:") && e.contains("(64, 40)"),
            "{e}"
        );
    }

    #[test]
    fn sixteen_bit_ir_frames_are_stretched() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("ir.png");
        let img =
            rdh_core::image::DepthMmImage::from_vec(4, 1, 1, vec![0, 100, 600, 1100]).unwrap();
        rdh_core::sequence::write_depth_png(&p, &img).unwrap();
        let g = read_gray(&p).unwrap();
        assert_eq!(g.data[0], 0);
        assert_eq!(g.data[3], 255);
        assert!((g.data[2] as i32 - 128).abs() <= 2, "{}", g.data[2]);
    }
}
