//! Real chessboards: OpenCV's left/right sample images (640x480, 9x6 inner corners, 25 mm) and
//! OpenCV's own reference calibration of the left camera (`left_intrinsics.yml`, flags = 2,
//! i.e. CALIB_FIX_ASPECT_RATIO with k1 k2 p1 p2 k3 free).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use opencv::core::{FileStorage, FileStorage_Mode};
use opencv::prelude::*;
use rdh_calib::{
    calibrate, detect_views, match_by_name, Board, CalibOptions, CameraSource, IntrinsicsOptions,
};
use std::path::PathBuf;

fn data() -> PathBuf {
    rdh_core::real_data::require_shared_data_dir().join("opencv-calib")
}

fn options() -> CalibOptions {
    CalibOptions {
        board: Board::new(9, 6, 0.025).unwrap(),
        intrinsics: IntrinsicsOptions {
            tangential: true,
            k3: true,
            fix_aspect_ratio: true,
        },
        ..Default::default()
    }
}

/// OpenCV's reference: fx, cx, cy.
fn reference() -> (f64, f64, f64) {
    let fs = FileStorage::new(
        data().join("left_intrinsics.yml").to_str().unwrap(),
        FileStorage_Mode::READ as i32,
        "",
    )
    .unwrap();
    assert_eq!(fs.get("flags").unwrap().to_i32().unwrap(), 2);
    let k = fs.get("camera_matrix").unwrap().mat().unwrap();
    let v = |r: i32, c: i32| *k.at_2d::<f64>(r, c).unwrap();
    (v(0, 0), v(0, 2), v(1, 2))
}

#[test]
#[ignore = "needs real data in ../shared/data or $RDH_DATA_DIR"]
fn left_intrinsics_match_opencv_and_stereo_baseline_is_84_mm() {
    let dir = data();
    let set = match_by_name(&[
        CameraSource::new("left", dir.join("left*.jpg")),
        CameraSource::new("right", dir.join("right*.jpg")),
    ])
    .unwrap();
    assert_eq!(set.names.len(), 13);
    let opts = options();
    let obs = detect_views(&set, &opts, &mut |_| {}).unwrap();
    let cal = calibrate(&set.names, &obs, &opts).unwrap();
    eprintln!("{}", cal.table());

    let (fx, cx, cy) = reference();
    let left = &cal.cameras[0];
    let k = &left.camera;
    eprintln!(
        "left: fx {:.3} (reference {fx:.3}, {:+.3}%), cx {:.3} ({cx:.3}), cy {:.3} ({cy:.3}), RMS {:.3}, {} views",
        k.fx,
        100.0 * (k.fx - fx) / fx,
        k.cx,
        k.cy,
        left.rms,
        left.used()
    );
    assert_eq!(left.used(), 13, "OpenCV's reference used all 13 views");
    assert!((k.fx - fx).abs() / fx < 0.005, "fx {} vs {fx}", k.fx);
    assert_eq!(k.fx, k.fy, "aspect ratio fixed");
    assert!((k.cx - cx).abs() < 2.0, "cx {} vs {cx}", k.cx);
    assert!((k.cy - cy).abs() < 2.0, "cy {} vs {cy}", k.cy);
    assert!(left.rms < 0.6, "left RMS {}", left.rms);

    let pair = &cal.pairs[0];
    let t = pair.refined.translation.vector * 1000.0;
    eprintln!(
        "left->right: t = ({:.2}, {:.2}, {:.2}) mm, |t| = {:.2} mm, rotation {:.3}°, RMS {:.3} px, {} of {} views",
        t.x,
        t.y,
        t.z,
        t.norm(),
        pair.refined.rotation.angle().to_degrees(),
        pair.rms,
        pair.inlier.iter().filter(|k| **k).count(),
        pair.shared()
    );
    assert!((t.norm() - 84.0).abs() < 3.0, "baseline {} mm", t.norm());
    assert!(t.x < -0.95 * t.norm(), "baseline not along -x: {t:?}");
    assert!(pair.rms < 0.6, "stereo RMS {}", pair.rms);
}
