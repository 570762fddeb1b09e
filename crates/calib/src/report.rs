//! The calibration report: a JSON document, a printed table and a picture of the worst view.
//!
//! Per camera: intrinsics, distortion, RMS reprojection error and, per view, the view's RMS (in
//! that camera's own calibration), how the board was found, and whether its corner order was
//! reversed to agree with the reference camera. Per camera pair: the refined extrinsics
//! (rotation matrix, translation in metres and millimetres, baseline), the RMS of the joint
//! refinement, and per view its RMS in both cameras and the eq. 7–8 estimate's residuals.
//!
//! The worst view is the (camera, view) with the largest per-view RMS; its picture shows the
//! detected corners (green circles), the reprojected corners (red crosses) and the error
//! vectors magnified [`ERROR_MAGNIFICATION`] times (yellow lines).

use crate::error::Result;
use crate::intrinsics::project_board;
use crate::pipeline::{read_gray, Calibration, ViewState};
use nalgebra::Point2;
use opencv::core::{Mat, Point, Scalar};
use opencv::imgproc;
use rdh_core::sequence::write_rgb_png;
use rdh_core::{Image, Pose};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// How many times the error vectors of the worst-view picture are magnified.
pub const ERROR_MAGNIFICATION: f64 = 10.0;

/// The board in the report.
#[derive(Debug, Clone, Serialize)]
pub struct BoardReport {
    /// Inner corners per row.
    pub cols: usize,
    /// Inner corners per column.
    pub rows: usize,
    /// Square size, metres.
    pub square_m: f64,
}

/// One camera's view in the report.
#[derive(Debug, Clone, Serialize)]
pub struct CameraViewReport {
    /// The view's name.
    pub view: String,
    /// The image.
    pub file: Option<PathBuf>,
    /// `used`, `missing` or `not_found`.
    pub state: &'static str,
    /// The detection attempt that found the board.
    pub method: Option<crate::detect::DetectionMethod>,
    /// RMS reprojection error, pixels.
    pub rms_px: Option<f64>,
    /// Corner order reversed to agree with the reference camera.
    pub flipped: bool,
}

/// One camera in the report.
#[derive(Debug, Clone, Serialize)]
pub struct CameraReport {
    /// The camera's name.
    pub name: String,
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Focal length x, pixels.
    pub fx: f64,
    /// Focal length y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// k1 k2 p1 p2 k3.
    pub distortion: [f64; 5],
    /// RMS reprojection error over the used views, pixels.
    pub rms_px: f64,
    /// OpenCV's standard deviations of fx, fy, cx, cy, pixels.
    pub std_dev_fx_fy_cx_cy: [f64; 4],
    /// The intrinsics were given (`--intrinsics`), not calibrated.
    pub intrinsics_given: bool,
    /// Views used.
    pub views_used: usize,
    /// Per view.
    pub views: Vec<CameraViewReport>,
}

/// One view of a camera pair in the report.
#[derive(Debug, Clone, Serialize)]
pub struct PairViewReport {
    /// The view's name.
    pub view: String,
    /// Used by the combination and refinement.
    pub inlier: bool,
    /// The eq. 7–8 estimate's rotation away from the combined one, degrees.
    pub eq78_rotation_residual_deg: f64,
    /// ... its translation away from the combined one, millimetres.
    pub eq78_translation_residual_mm: f64,
    /// RMS of the refinement in the reference camera, pixels.
    pub reference_rms_px: Option<f64>,
    /// RMS of the refinement in the other camera, pixels.
    pub rms_px: Option<f64>,
}

/// One camera pair in the report.
#[derive(Debug, Clone, Serialize)]
pub struct PairReport {
    /// The reference camera.
    pub from: String,
    /// The other camera.
    pub to: String,
    /// Rotation of `p_to = R p_from + t`, row-major.
    pub rotation: [[f64; 3]; 3],
    /// Its angle, degrees.
    pub rotation_deg: f64,
    /// Translation, metres.
    pub t_m: [f64; 3],
    /// Translation, millimetres.
    pub t_mm: [f64; 3],
    /// |t|, millimetres.
    pub baseline_mm: f64,
    /// The eq. 7–8 combination before refinement: translation, millimetres.
    pub eq78_t_mm: [f64; 3],
    /// ... and its rotation's angle to the refined one, degrees.
    pub eq78_rotation_to_refined_deg: f64,
    /// RMS of the joint refinement over both cameras, pixels.
    pub rms_px: f64,
    /// Views shared by both cameras.
    pub views_shared: usize,
    /// Views used (shared minus rejected).
    pub views_used: usize,
    /// Views rejected as outliers.
    pub rejected_views: Vec<String>,
    /// Per shared view.
    pub views: Vec<PairViewReport>,
}

/// The worst view.
#[derive(Debug, Clone, Serialize)]
pub struct WorstView {
    /// The camera.
    pub camera: String,
    /// The view.
    pub view: String,
    /// Its RMS, pixels.
    pub rms_px: f64,
    /// The picture, when written.
    pub png: Option<PathBuf>,
}

/// The whole report.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The board.
    pub board: BoardReport,
    /// The views' names.
    pub views: Vec<String>,
    /// Per camera; the first is the reference.
    pub cameras: Vec<CameraReport>,
    /// Reference camera to every other camera.
    pub extrinsics: Vec<PairReport>,
    /// The view with the largest RMS.
    pub worst_view: Option<WorstView>,
    /// Warnings.
    pub warnings: Vec<String>,
}

fn mm(v: nalgebra::Vector3<f64>) -> [f64; 3] {
    [1000.0 * v.x, 1000.0 * v.y, 1000.0 * v.z]
}

fn rotation_rows(p: &Pose) -> [[f64; 3]; 3] {
    let r = p.rotation.to_rotation_matrix().into_inner();
    [
        [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
        [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
        [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
    ]
}

impl Calibration {
    /// The (camera index, view index, RMS) of the worst used view.
    pub fn worst_view(&self) -> Option<(usize, usize, f64)> {
        let mut worst: Option<(usize, usize, f64)> = None;
        for (c, cam) in self.cameras.iter().enumerate() {
            for (v, view) in cam.views.iter().enumerate() {
                if let Some(rms) = view.rms {
                    if worst.map(|w| rms > w.2).unwrap_or(true) {
                        worst = Some((c, v, rms));
                    }
                }
            }
        }
        worst
    }

    /// The report (the worst view's picture path filled in by the caller, if written).
    pub fn report(&self, worst_png: Option<&Path>) -> Report {
        let names = &self.view_names;
        let cameras = self
            .cameras
            .iter()
            .map(|c| CameraReport {
                name: c.name.clone(),
                width: c.camera.width,
                height: c.camera.height,
                fx: c.camera.fx,
                fy: c.camera.fy,
                cx: c.camera.cx,
                cy: c.camera.cy,
                distortion: c.camera.distortion.to_array(),
                rms_px: c.rms,
                std_dev_fx_fy_cx_cy: c.std_dev,
                intrinsics_given: c.given,
                views_used: c.used(),
                views: c
                    .views
                    .iter()
                    .zip(names)
                    .map(|(v, n)| CameraViewReport {
                        view: n.clone(),
                        file: v.file.clone(),
                        state: match v.state {
                            ViewState::Used => "used",
                            ViewState::Missing => "missing",
                            ViewState::NotFound => "not_found",
                        },
                        method: v.method,
                        rms_px: v.rms,
                        flipped: v.flipped,
                    })
                    .collect(),
            })
            .collect();
        let extrinsics = self
            .pairs
            .iter()
            .map(|p| {
                let views = (0..names.len())
                    .filter_map(|v| {
                        let est = p.per_view[v]?;
                        Some(PairViewReport {
                            view: names[v].clone(),
                            inlier: p.inlier[v],
                            eq78_rotation_residual_deg: est
                                .rotation
                                .angle_to(&p.combined.rotation)
                                .to_degrees(),
                            eq78_translation_residual_mm: 1000.0
                                * (est.translation.vector - p.combined.translation.vector).norm(),
                            reference_rms_px: p.per_view_rms[v].map(|e| e[0]),
                            rms_px: p.per_view_rms[v].map(|e| e[1]),
                        })
                    })
                    .collect();
                PairReport {
                    from: self.cameras[p.reference].name.clone(),
                    to: self.cameras[p.camera].name.clone(),
                    rotation: rotation_rows(&p.refined),
                    rotation_deg: p.refined.rotation.angle().to_degrees(),
                    t_m: p.refined.translation.vector.into(),
                    t_mm: mm(p.refined.translation.vector),
                    baseline_mm: 1000.0 * p.refined.translation.vector.norm(),
                    eq78_t_mm: mm(p.combined.translation.vector),
                    eq78_rotation_to_refined_deg: p
                        .combined
                        .rotation
                        .angle_to(&p.refined.rotation)
                        .to_degrees(),
                    rms_px: p.rms,
                    views_shared: p.shared(),
                    views_used: p.inlier.iter().filter(|k| **k).count(),
                    rejected_views: p.rejected().iter().map(|&v| names[v].clone()).collect(),
                    views,
                }
            })
            .collect();
        let worst_view = self.worst_view().map(|(c, v, rms)| WorstView {
            camera: self.cameras[c].name.clone(),
            view: names[v].clone(),
            rms_px: rms,
            png: worst_png.map(Path::to_path_buf),
        });
        Report {
            board: BoardReport {
                cols: self.board.cols,
                rows: self.board.rows,
                square_m: self.board.square,
            },
            views: names.clone(),
            cameras,
            extrinsics,
            worst_view,
            warnings: self.warnings.clone(),
        }
    }

    /// The report as a printable table.
    pub fn table(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!(
            "{:<10} {:>9} {:>9} {:>9} {:>8} {:>8} {:>8} {:>8} {:>7} {:>7}\n",
            "camera", "size", "fx", "fy", "cx", "cy", "k1", "k2", "RMS px", "views"
        ));
        for c in &self.cameras {
            let k = &c.camera;
            s.push_str(&format!(
                "{:<10} {:>9} {:>9.3} {:>9.3} {:>8.3} {:>8.3} {:>8.4} {:>8.4} {:>7.3} {:>3}/{:<3}{}\n",
                c.name,
                format!("{}x{}", k.width, k.height),
                k.fx,
                k.fy,
                k.cx,
                k.cy,
                k.distortion.k1,
                k.distortion.k2,
                c.rms,
                c.used(),
                c.views.len(),
                if c.given { " (intrinsics given)" } else { "" }
            ));
        }
        s.push_str(
            "\nper-view RMS (px, each camera's own calibration; * = corner order reversed)\n",
        );
        s.push_str(&format!("{:<12}", "view"));
        for c in &self.cameras {
            s.push_str(&format!(" {:>10}", c.name));
        }
        s.push('\n');
        for (v, name) in self.view_names.iter().enumerate() {
            s.push_str(&format!("{name:<12}"));
            for c in &self.cameras {
                let view = &c.views[v];
                let cell = match (view.state, view.rms) {
                    (ViewState::Used, Some(r)) => {
                        format!("{r:.3}{}", if view.flipped { "*" } else { " " })
                    }
                    (ViewState::Used, None) => "?".to_string(),
                    (ViewState::Missing, _) => "missing".to_string(),
                    (ViewState::NotFound, _) => "dropped".to_string(),
                };
                s.push_str(&format!(" {cell:>10}"));
            }
            s.push('\n');
        }
        if !self.pairs.is_empty() {
            s.push_str(&format!(
                "\n{:<18} {:>9} {:>28} {:>9} {:>7} {:>9}\n",
                "extrinsics", "|t| mm", "t mm (x, y, z)", "rot deg", "RMS px", "views"
            ));
            for p in &self.pairs {
                let t = mm(p.refined.translation.vector);
                s.push_str(&format!(
                    "{:<18} {:>9.2} {:>28} {:>9.3} {:>7.3} {:>5}/{:<3}\n",
                    p.name,
                    1000.0 * p.refined.translation.vector.norm(),
                    format!("({:.2}, {:.2}, {:.2})", t[0], t[1], t[2]),
                    p.refined.rotation.angle().to_degrees(),
                    p.rms,
                    p.inlier.iter().filter(|k| **k).count(),
                    p.shared()
                ));
            }
        }
        if let Some((c, v, rms)) = self.worst_view() {
            s.push_str(&format!(
                "\nworst view: {} in {} ({rms:.3} px)\n",
                self.view_names[v], self.cameras[c].name
            ));
        }
        for w in &self.warnings {
            s.push_str(&format!("warning: {w}\n"));
        }
        s
    }

    /// Draw a view of a camera: detected corners, reprojections, magnified error vectors.
    /// `None` when the view has no image file or was not used.
    pub fn draw_view(&self, camera: usize, view: usize) -> Result<Option<Image<u8>>> {
        let Some(cam) = self.cameras.get(camera) else {
            return Ok(None);
        };
        let Some(v) = cam.views.get(view) else {
            return Ok(None);
        };
        let (Some(file), Some(corners), Some(pose)) = (&v.file, &v.corners, &v.cam_from_board)
        else {
            return Ok(None);
        };
        let gray = read_gray(file)?;
        let mut rgb = Mat::default();
        imgproc::cvt_color_def(&gray.to_mat()?, &mut rgb, imgproc::COLOR_GRAY2RGB)?;
        let reprojected = project_board(&self.board, &cam.camera, pose)?;
        let scale = (gray.width.max(gray.height) as f64 / 640.0).max(1.0);
        let thick = scale.round() as i32;
        let radius = (4.0 * scale).round() as i32;
        let at = |p: &Point2<f64>| Point::new(p.x.round() as i32, p.y.round() as i32);
        let (green, red, yellow) = (
            Scalar::new(0.0, 220.0, 0.0, 0.0),
            Scalar::new(255.0, 30.0, 30.0, 0.0),
            Scalar::new(255.0, 230.0, 0.0, 0.0),
        );
        for (d, r) in corners.iter().zip(&reprojected) {
            let tip = d + (r - d) * ERROR_MAGNIFICATION;
            imgproc::line(
                &mut rgb,
                at(d),
                at(&tip),
                yellow,
                thick,
                imgproc::LINE_AA,
                0,
            )?;
            imgproc::circle(&mut rgb, at(d), radius, green, thick, imgproc::LINE_AA, 0)?;
            imgproc::draw_marker(
                &mut rgb,
                at(r),
                red,
                imgproc::MARKER_CROSS,
                2 * radius,
                thick,
                imgproc::LINE_AA,
            )?;
        }
        if let Some(first) = corners.first() {
            imgproc::put_text(
                &mut rgb,
                "0",
                at(&(first + nalgebra::Vector2::new(radius as f64, -(radius as f64)))),
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.5 * scale,
                green,
                thick,
                imgproc::LINE_AA,
                false,
            )?;
        }
        let label = format!(
            "{} view {}: RMS {:.3} px (green: detected, red: reprojected, yellow: error x{})",
            cam.name,
            self.view_names[view],
            v.rms.unwrap_or(f64::NAN),
            ERROR_MAGNIFICATION
        );
        imgproc::put_text(
            &mut rgb,
            &label,
            Point::new((8.0 * scale) as i32, (20.0 * scale) as i32),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.45 * scale,
            yellow,
            thick,
            imgproc::LINE_AA,
            false,
        )?;
        Ok(Some(Image::from_mat(&rgb)?))
    }

    /// Write the worst view's picture; `false` when there is nothing to draw (no image files).
    pub fn write_worst_view_png(&self, path: &Path) -> Result<bool> {
        let Some((c, v, _)) = self.worst_view() else {
            return Ok(false);
        };
        match self.draw_view(c, v)? {
            Some(img) => {
                write_rgb_png(path, &img)?;
                Ok(true)
            }
            None => Ok(false),
        }
    }
}
