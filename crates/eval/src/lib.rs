//! Trajectory evaluation for rdhslam, matching what [evo](https://github.com/MichaelGrupp/evo)
//! (`evo_ape`, `evo_rpe`) reports, so numbers from this crate and from evo can be compared
//! directly.
//!
//! The model: a trajectory is a list of stamped camera-to-world poses (TUM convention, metres,
//! seconds). An evaluation of an estimate against a reference
//! 1. associates poses by nearest timestamp within a maximum difference ([`mod@associate`]);
//! 2. optionally moves the estimate onto the reference ([`align`]): Umeyama SE(3) or Sim(3)
//!    on the camera centres, scale only, or origin alignment;
//! 3. computes per-pose errors and their statistics ([`stats`]):
//!    - [`mod@ape`]: absolute position error (evo's APE, translation part),
//!    - [`mod@rpe`]: relative pose error over a delta in frames or metres (evo's RPE, translation
//!      part), with the drift per metre,
//!    - [`compare`]: trajectory-vs-trajectory position difference (max / RMS / mean), the
//!      paper's comparison of rdhslam against plain ORB-SLAM2.
//!
//! [`person_points`] measures a dense map instead: the share of its points that people left
//! (near a true body, off the true static surface), against a synthetic sequence's ground truth.
//!
//! Assumptions, as in evo: timestamps of both trajectories are on the same clock up to a known
//! constant offset; the association snaps to existing poses (no interpolation); alignment uses
//! positions only. All result types serialise with serde (the CLI writes them to `eval.json`).
//!
//! ```
//! use nalgebra::{Isometry3, Vector3};
//! use rdh_core::{StampedPose, Trajectory};
//! use rdh_eval::{ape, AlignMode, ApeOptions};
//!
//! // A reference on a curve in the floor plane, and an estimate that is the same path in
//! // another world frame with every other pose 1 cm too high.
//! let reference = Trajectory::new(
//!     (0..10)
//!         .map(|i| {
//!             let t = f64::from(i);
//!             StampedPose {
//!                 timestamp: 0.1 * t,
//!                 world_from_cam: Isometry3::translation(0.1 * t, 0.02 * t * t, 0.0),
//!             }
//!         })
//!         .collect(),
//! );
//! let other_world = Isometry3::new(Vector3::new(1.0, 2.0, 0.5), Vector3::new(0.0, 0.0, 0.3));
//! let estimate = Trajectory::new(
//!     reference
//!         .poses
//!         .iter()
//!         .enumerate()
//!         .map(|(i, p)| StampedPose {
//!             timestamp: p.timestamp,
//!             world_from_cam: other_world
//!                 * Isometry3::translation(0.0, 0.0, 0.01 * (i % 2) as f64)
//!                 * p.world_from_cam,
//!         })
//!         .collect(),
//! );
//! // As `evo_ape tum REF EST -a`: associate, align SE(3), position error.
//! let options = ApeOptions { align: AlignMode::Se3, ..ApeOptions::default() };
//! let result = ape(&reference, &estimate, &options)?;
//! assert_eq!(result.num_associated, 10);
//! // The frame change vanishes; the alignment takes the mean height, leaving ±5 mm.
//! assert!((result.stats.rmse - 0.005).abs() < 2e-4, "{}", result.stats.rmse);
//! # Ok::<(), rdh_eval::EvalError>(())
//! ```

pub mod align;
pub mod ape;
pub mod associate;
pub mod compare;
pub mod error;
pub mod person_points;
pub mod rpe;
pub mod stats;

pub use align::{align_trajectory, umeyama, AlignMode, Alignment};
pub use ape::{ape, ape_associated, ApeOptions, ApeResult, PoseError};
pub use associate::{associate, Associated, AssociationOptions};
pub use compare::{compare_trajectories, CompareOptions, Comparison};
pub use error::{EvalError, Result};
pub use rpe::{rpe, rpe_associated, Delta, PairError, RpeOptions, RpeResult};
pub use stats::ErrorStats;
