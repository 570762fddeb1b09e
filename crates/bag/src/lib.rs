//! rdhslam's recorded-bag input: what a Kinect V2 + FLIR rig records with ROS, read
//! streaming.
//!
//! - [`reader`]: messages in file order from a ROS 1 `.bag` ([`ros1`]'s own streaming
//!   reader), an MCAP file (the `mcap` crate), a ROS 2 `.db3` (`rusqlite`) or a ROS 2 bag
//!   folder (`metadata.yaml`).
//! - [`msg`]: `Header`, `Image`, `CompressedImage`, `CameraInfo` from ROS 1 or CDR bytes.
//! - [`decode`]: pixels into the core's images; depth units from the encoding.
//! - [`frames`]: colour, depth and thermal paired by header stamps (the sequence folder's
//!   rule), read streaming.
//! - [`info`]: what a bag holds. [`calibration`]: a rig skeleton from CameraInfo.
//!
//! Assumptions: the streams' header stamps share one clock (the recorder's or the driver's);
//! every topic keeps one message type.

pub mod calibration;
mod db3;
pub mod decode;
pub mod error;
pub mod frames;
pub mod info;
mod mcap_file;
pub mod msg;
pub mod reader;
mod ros1;

pub use error::{BagError, Result};
pub use frames::{BagFrames, FrameOptions, PairingReport, Topics};
pub use reader::{is_bag, BagReader};
