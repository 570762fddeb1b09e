//! Track a sequence folder (or a bag) through the library and write the camera trajectory.
//!
//! The frames are prepared as `rdhslam run` prepares them (read, registered into the depth
//! frame, masked by the thermal image, undistorted), the SLAM system is set up as it sets it
//! up, and the frames are tracked one by one on the deterministic schedule, so the trajectory
//! equals `rdhslam run SEQUENCE OUT --deterministic`'s `CameraTrajectory.txt`.
//!
//! ```sh
//! cargo run --release --example track_folder -- SEQUENCE TRAJECTORY.txt [--no-thermal-mask]
//! ```

use anyhow::{bail, Context, Result};
use rdhslam::core::tum::write_tum;
use rdhslam::pipeline::{new_slam_system, FramePreparer, MaskSource, RunConfig};
use rdhslam::slam::TrackingState;
use std::path::PathBuf;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(sequence), Some(output)) = (args.first(), args.get(1)) else {
        bail!("usage: track_folder SEQUENCE TRAJECTORY.txt [--no-thermal-mask]");
    };
    let mut config = RunConfig::new(sequence);
    config.deterministic = true;
    if args.iter().any(|a| a == "--no-thermal-mask") {
        config.mask = MaskSource::None;
    }

    let mut frames = FramePreparer::open(&config)?;
    let mut slam = new_slam_system(&config, frames.rig())?;
    let mut lost = 0;
    for index in 0..frames.len() {
        let frame = frames.prepare(index)?;
        let stats = frame
            .track(&mut slam)
            .with_context(|| format!("tracking frame {index}"))?;
        if stats.state != TrackingState::Ok {
            lost += 1;
        }
        if stats.keyframe {
            println!(
                "frame {index}: keyframe, {} inliers, {} keyframes in the map",
                stats.n_inliers, stats.n_keyframes
            );
        }
    }
    // Local mapping and loop closing finish the frames in flight before the poses are read.
    slam.finish()?;
    let trajectory = slam.camera_trajectory();
    write_tum(&PathBuf::from(output), &trajectory)?;
    println!(
        "{} frames, {} not tracked; {} poses written to {output}",
        frames.len(),
        lost,
        trajectory.poses.len()
    );
    Ok(())
}
