//! rdhslam core: the types and file formats every stage shares.
//!
//! - [`camera`]: the pinhole camera with Brown–Conrady distortion (k1, k2, p1, p2, k3).
//! - [`pose`]: rigid transforms named for what they map (`world_from_cam`), trajectories.
//! - [`image`] and [`frame`]: plain images and the RDH frame (registered RGB, depth, thermal).
//! - [`calibration`]: the rig file (OpenCV FileStorage YAML).
//! - [`sequence`]: the sequence folder reader (TUM-style lists, timestamp association).
//! - [`tum`], [`kitti`], [`euroc`]: trajectory files (TUM, KITTI odometry, EuRoC CSV);
//!   [`trajectory_file`] tells them apart and reads or writes any of them.
//! - [`undistort`]: images resampled from the distorted depth camera onto its ideal pinhole.
//! - [`atomic`]: outputs written to a temporary name and renamed.
//!
//! Units are metres, seconds and radians inside the code; millimetres only at the file boundary.

pub mod atomic;
pub mod calibration;
pub mod camera;
pub mod error;
pub mod euroc;
pub mod frame;
pub mod fs_yaml;
pub mod image;
pub mod kitti;
pub mod pose;
pub mod real_data;
pub mod sequence;
mod text_lines;
pub mod trajectory_file;
pub mod tum;
pub mod undistort;

pub use calibration::{Rig, ThermalCamera, ThermalEncoding, ThermalPolarity};
pub use camera::{Distortion, PinholeCamera};
pub use error::{CoreError, Result};
pub use frame::{RawFrame, RdhFrame, ThermalImage};
pub use image::Image;
pub use pose::{Pose, StampedPose, Trajectory};
pub use sequence::{Sequence, SequenceOptions};
