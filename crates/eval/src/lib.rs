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
//! Assumptions, as in evo: timestamps of both trajectories are on the same clock up to a known
//! constant offset; the association snaps to existing poses (no interpolation); alignment uses
//! positions only. All result types serialise with serde (the CLI writes them to `eval.json`).

pub mod align;
pub mod ape;
pub mod associate;
pub mod compare;
pub mod error;
pub mod rpe;
pub mod stats;

pub use align::{align_trajectory, umeyama, AlignMode, Alignment};
pub use ape::{ape, ape_associated, ApeOptions, ApeResult, PoseError};
pub use associate::{associate, Associated, AssociationOptions};
pub use compare::{compare_trajectories, CompareOptions, Comparison};
pub use error::{EvalError, Result};
pub use rpe::{rpe, rpe_associated, Delta, PairError, RpeOptions, RpeResult};
pub use stats::ErrorStats;
