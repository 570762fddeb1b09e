//! rdhslam: visual SLAM for indoor scenes with moving people, from RGB-D plus thermal.
//!
//! The root package is the facade: it re-exports the stage crates, owns the one `cxx` bridge to
//! the C++ backend (private, used only by its safe wrapper [`slam`]), the pipeline that ties the
//! stages together ([`pipeline`]), the plots and, with the cargo feature `rerun`, the Rerun
//! recording of a run (`viewer`).

pub use rdh_bag as bag;
pub use rdh_core as core;
pub use rdh_eval as eval;
pub use rdh_mask as mask;
pub use rdh_register as register;

pub mod dense;
mod ffi;
pub mod pipeline;
pub mod plot;
pub mod slam;
#[cfg(feature = "rerun")]
pub mod viewer;
