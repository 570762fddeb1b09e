//! The SLAM core (tracker + local mapping) through the bridge on the real 7-Scenes 50 frames:
//! every frame tracked, SE(3)-aligned ATE against the ground truth, repeatable, and bad input
//! rejected with an error.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::to_gray;
use rdhslam::core::real_data::require_shared_data_dir;
use rdhslam::core::tum::read_tum;
use rdhslam::core::{Sequence, SequenceOptions, Trajectory};
use rdhslam::eval::{ape, AlignMode, ApeOptions};
use rdhslam::pipeline::settings::default_vocabulary;
use rdhslam::slam::{FrameStats, Pinhole, SlamSettings, SlamSystem, TrackingState, Vocabulary};

const CAM: Pinhole = Pinhole {
    fx: 585.0,
    fy: 585.0,
    cx: 320.0,
    cy: 240.0,
};

fn run_seven_scenes() -> (Trajectory, Vec<FrameStats>) {
    let mut slam = SlamSystem::new(&SlamSettings::for_camera(CAM, 640, 480)).unwrap();
    let stats = track_seven_scenes(&mut slam);
    (slam.camera_trajectory(), stats)
}

fn track_seven_scenes(slam: &mut SlamSystem) -> Vec<FrameStats> {
    let root = require_shared_data_dir().join("7scenes-50");
    let seq = Sequence::open(&root, &SequenceOptions::default()).unwrap();
    let mut stats = Vec::new();
    for i in 0..seq.len() {
        let frame = seq.load(i).unwrap();
        let gray = to_gray(&frame.rgb.data);
        let depth: Vec<f32> = frame
            .depth
            .data
            .iter()
            .map(|&d| d as f32 / 1000.0)
            .collect();
        stats.push(slam.track(&gray, &depth, None, frame.timestamp).unwrap());
    }
    stats
}

#[test]
#[ignore = "needs real data in ../shared/data or $RDH_DATA_DIR"]
fn seven_scenes_50_frames_tracked_with_small_ate_and_repeatable() {
    let (estimate, stats) = run_seven_scenes();
    let lost: Vec<usize> = (0..stats.len())
        .filter(|&i| stats[i].state != TrackingState::Ok)
        .collect();
    assert!(lost.is_empty(), "frames not tracked: {lost:?}");
    assert_eq!(estimate.len(), 50);
    let root = require_shared_data_dir().join("7scenes-50");
    let reference = read_tum(&root.join("groundtruth.txt")).unwrap();
    let options = ApeOptions {
        align: AlignMode::Se3,
        ..ApeOptions::default()
    };
    let result = ape(&reference, &estimate, &options).unwrap();
    let mut times: Vec<f64> = stats.iter().map(FrameStats::ms_tracking).collect();
    times.sort_by(f64::total_cmp);
    let keyframes = stats.iter().filter(|s| s.keyframe).count();
    println!(
        "7-Scenes 50 (SLAM): ATE RMSE {:.2} cm, max {:.2} cm; {keyframes} keyframes, {} map \
         points; tracking median {:.1} ms",
        result.stats.rmse * 100.0,
        result.stats.max * 100.0,
        stats.last().unwrap().n_map_points,
        times[times.len() / 2]
    );
    assert!(result.stats.rmse < 0.03, "ATE RMSE {} m", result.stats.rmse);

    let (again, _) = run_seven_scenes();
    assert_eq!(again, estimate, "two runs on the same frames differ");
}

#[test]
#[ignore = "needs real data in ../shared/data or $RDH_DATA_DIR"]
fn a_keyframe_mapped_while_another_waits_leaves_its_local_ba_to_the_next() {
    // With a mapping delay longer than the run nothing is mapped until the end, when every
    // keyframe but the newest finds another waiting behind it.
    let mut settings = SlamSettings::for_camera(CAM, 640, 480);
    settings.mapping_delay_frames = 1000;
    let mut slam = SlamSystem::new(&settings).unwrap();
    let stats = track_seven_scenes(&mut slam);
    let made = stats.iter().filter(|s| s.keyframe).count() as i64;
    assert!(
        stats.iter().all(|s| s.state == TrackingState::Ok),
        "a frame was not tracked"
    );
    assert_eq!(
        slam.mapping_stats().keyframes_processed,
        0,
        "mapped before the end"
    );
    slam.finish().unwrap();
    let m = slam.mapping_stats();
    println!(
        "keyframes: {made} made, {} processed, {} hurried, {} local BAs",
        m.keyframes_processed, m.keyframes_hurried, m.bundle_adjustments
    );
    assert!(made >= 3, "{made} keyframes: too few waited");
    assert_eq!(m.keyframes_processed, made);
    assert_eq!(m.keyframes_hurried, m.keyframes_processed - 1);
    assert_eq!(m.bundle_adjustments, 1);
    assert_eq!(slam.local_ba_records().len(), 1);

    // At once (delay 0) no keyframe ever waits.
    settings.mapping_delay_frames = 0;
    let mut slam = SlamSystem::new(&settings).unwrap();
    track_seven_scenes(&mut slam);
    slam.finish().unwrap();
    let m = slam.mapping_stats();
    assert_eq!(m.keyframes_hurried, 0);
    assert!(m.bundle_adjustments >= m.keyframes_processed - 2, "{m:?}");
}

#[test]
fn bad_settings_and_buffers_are_errors() {
    let mut s = SlamSettings::for_camera(CAM, 640, 480);
    s.bf = 0.0;
    let e = SlamSystem::new(&s).unwrap_err().to_string();
    assert!(e.contains("Camera.bf"), "{e}");
    let mut slam = SlamSystem::new(&SlamSettings::for_camera(CAM, 640, 480)).unwrap();
    let e = slam
        .track(&[0; 10], &[0.0; 10], None, 0.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("640x480"), "{e}");
    // All-zero depth: no map can start, the frame is reported, nothing breaks.
    let gray = vec![128u8; 640 * 480];
    let depth = vec![0f32; 640 * 480];
    let st = slam.track(&gray, &depth, None, 0.0).unwrap();
    assert_eq!(st.state, TrackingState::NotInitialized);
    assert!(slam.camera_trajectory().is_empty());
}

#[test]
fn vocabulary_is_taken_before_the_first_frame_only() {
    let v = Vocabulary::load(&default_vocabulary()).unwrap();
    let mut slam = SlamSystem::new(&SlamSettings::for_camera(CAM, 640, 480)).unwrap();
    slam.set_vocabulary(&v).unwrap();
    let gray = vec![128u8; 640 * 480];
    let depth = vec![0f32; 640 * 480];
    slam.track(&gray, &depth, None, 0.0).unwrap();
    // Keyframes made before it would be missing from the place-recognition database.
    let e = slam.set_vocabulary(&v).unwrap_err().to_string();
    assert!(e.contains("before the first frame"), "{e}");
}
