//! rdhslam calibration: intrinsics of the RGB, IR (= depth) and thermal cameras and the
//! extrinsics depth→RGB and depth→thermal, from synchronous views of a chessboard (paper
//! §1.1–1.3; the heated hollow board has 7x4 squares of 30 mm, i.e. 6x3 inner corners).
//!
//! Model and assumptions:
//! - Each camera is a pinhole with Brown–Conrady distortion ([`rdh_core::camera`]); k1, k2 by
//!   default, optionally p1, p2 and k3, optionally fx = fy.
//! - The board is planar and rigid, its corners at `(c s, r s, 0)`; it is fully visible in a
//!   view or the view is dropped for that camera. The board is 180°-symmetric, so the corner
//!   order of each camera is made consistent with the reference camera's by geometry.
//! - Views are synchronous: the board does not move between the cameras' images of one view.
//! - The reference frame is the depth (IR) camera's: the depth image comes from the IR sensor,
//!   so the depth camera is calibrated on IR images (the board is invisible in depth).
//! - Per-view extrinsics follow eq. 7–8 (`R_d→x = R_x R_d⁻¹`, `t_d→x = t_x − R_d→x t_d`),
//!   combined robustly, then refined per camera pair with OpenCV's `stereoCalibrate` with
//!   the intrinsics fixed ([`extrinsics`]). The refinement is joint over all views of a pair
//!   (the reference camera's board poses are re-estimated with the extrinsics); the two pairs
//!   of a rig are refined separately. Why `stereoCalibrate` and not Ceres: its
//!   Levenberg–Marquardt minimises exactly the reprojection error of a pair over the extrinsics
//!   and the per-view board poses, intrinsics fixed, starting from the eq. 7–8 estimate
//!   (`CALIB_USE_EXTRINSIC_GUESS`); Ceres lives in the C++ backend behind the one cxx bridge,
//!   which other work owns. A three-camera problem would also share the reference camera's
//!   board poses between the two pairs; the pairs alone reach 0.5 / 2.2 mm and 0.09 / 0.05° on a
//!   rendered set with every intrinsic estimated from its images (`tests/synth_e2e.rs`).
//!
//! Modules: [`board`], [`detect`] (robust detection), [`intrinsics`], [`extrinsics`],
//! [`input`] (image folders, view matching), [`pipeline`] (the whole run), [`report`] (JSON,
//! table, worst-view picture), [`render`] (synthetic board images for tests), [`synthetic`]
//! (synthetic calibration sets with known truth).

pub mod board;
mod cv;
pub mod detect;
pub mod error;
pub mod extrinsics;
pub mod input;
pub mod intrinsics;
pub mod pipeline;
pub mod render;
pub mod report;
pub mod synthetic;

pub use board::Board;
pub use detect::{detect_board, DetectOptions, Detection, DetectionMethod};
pub use error::{CalibError, Result};
pub use input::{match_by_lists, match_by_name, CameraSource, ViewSet};
pub use intrinsics::IntrinsicsOptions;
pub use pipeline::{
    calibrate, detect_views, CalibOptions, Calibration, CameraObservations, Observation, Progress,
    ThermalSettings,
};
pub use report::Report;

use rdh_core::Rig;
use std::path::{Path, PathBuf};

/// The calibration file's name.
pub const CALIBRATION_FILE: &str = "calibration.yaml";
/// The report's name.
pub const REPORT_FILE: &str = "calibration_report.json";
/// The worst view's picture's name.
pub const WORST_VIEW_FILE: &str = "calibration_worst_view.png";

/// The files a run wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// The rig file, when a rig was given.
    pub calibration: Option<PathBuf>,
    /// The JSON report.
    pub report: PathBuf,
    /// The worst view's picture, when there was an image to draw on.
    pub worst_view: Option<PathBuf>,
}

/// Write the rig file (if any), the JSON report and the worst view's picture into `out_dir`
/// (created if needed), each atomically.
pub fn write_outputs(
    calibration: &Calibration,
    rig: Option<&Rig>,
    out_dir: &Path,
) -> Result<Outputs> {
    std::fs::create_dir_all(out_dir).map_err(|e| CalibError::io(out_dir, e))?;
    let calibration_path = match rig {
        Some(rig) => {
            let path = out_dir.join(CALIBRATION_FILE);
            rig.write(&path)?;
            Some(path)
        }
        None => None,
    };
    let png = out_dir.join(WORST_VIEW_FILE);
    let worst_view = calibration.write_worst_view_png(&png)?.then_some(png);
    let report_path = out_dir.join(REPORT_FILE);
    let report = calibration.report(worst_view.as_deref());
    let json = serde_json::to_string_pretty(&report)
        .map_err(|e| CalibError::Invalid(format!("cannot serialise the report: {e}")))?;
    rdh_core::atomic::write_atomic(&report_path, json.as_bytes())?;
    Ok(Outputs {
        calibration: calibration_path,
        report: report_path,
        worst_view,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{generate, SimOptions, SimRig};
    use rdh_core::ThermalPolarity;

    #[test]
    fn written_files_read_back() {
        let rig = SimRig::paper();
        let set = generate(
            &rig,
            &Board::paper(),
            &SimOptions {
                views: 30,
                aim_weights: vec![1.0, 1.0, 2.0],
                ..Default::default()
            },
        );
        let cal = calibrate(&set.names, &set.observations, &CalibOptions::default()).unwrap();
        let settings = ThermalSettings {
            polarity: ThermalPolarity::WhiteHot,
            temp_min: 18.0,
            temp_max: 40.0,
        };
        let file = cal
            .to_rig("ir", "rgb", Some(("thermal", settings)), 1000.0)
            .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let out = write_outputs(&cal, Some(&file), &dir.path().join("new")).unwrap();
        // Read back through OpenCV's FileStorage (Rig::read).
        let back = Rig::read(out.calibration.as_ref().unwrap()).unwrap();
        assert_eq!(back.depth, cal.cameras[0].camera);
        assert_eq!(back.rgb, cal.cameras[1].camera);
        let t = back.thermal.unwrap();
        assert_eq!(t.camera, cal.cameras[2].camera);
        assert_eq!(
            (t.polarity, t.temp_min, t.temp_max),
            (ThermalPolarity::WhiteHot, 18.0, 40.0)
        );
        assert_eq!(back.depth_factor, 1000.0);
        let moved = back.rgb_from_depth.inverse() * cal.pairs[0].refined;
        assert!(moved.translation.vector.norm() < 1e-12 && moved.rotation.angle() < 1e-9);
        let moved = t.thermal_from_depth.inverse() * cal.pairs[1].refined;
        assert!(moved.translation.vector.norm() < 1e-12 && moved.rotation.angle() < 1e-9);
        // The report: every camera and pair; no picture without image files.
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out.report).unwrap()).unwrap();
        assert_eq!(report["cameras"][2]["name"], "thermal");
        assert_eq!(report["extrinsics"][1]["to"], "thermal");
        let rms = report["extrinsics"][0]["rms_px"].as_f64().unwrap();
        assert!(rms > 0.0 && rms < 0.2, "{rms}");
        assert!(out.worst_view.is_none());
        assert!(report["worst_view"]["png"].is_null());
        assert!(cal.table().contains("ir->thermal"));
    }
}
