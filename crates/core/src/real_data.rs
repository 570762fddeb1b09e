//! Where the real recorded test data lives.
//!
//! Tests read `../shared/data` relative to the project root, or the folder named by the
//! `RDH_DATA_DIR` environment variable. Real-data tests are `#[ignore]`d with a reason and
//! `scripts/test` runs them (`--include-ignored`) when the folder exists, so a fresh clone without
//! the data shows them as ignored instead of passing silently.

use std::path::PathBuf;

/// The reason string used on every real-data test's `#[ignore]`.
pub const IGNORE_REASON: &str = "needs real data in ../shared/data or $RDH_DATA_DIR";

/// The real-data folder, if it exists.
pub fn shared_data_dir() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("RDH_DATA_DIR") {
        let dir = PathBuf::from(dir);
        return dir.is_dir().then_some(dir);
    }
    // This crate sits at <root>/crates/core; the data sits beside the project root.
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = root.join("../shared/data");
    dir.is_dir().then_some(dir)
}

/// The real-data folder, or a panic that says it is missing (for tests that were asked to run).
#[allow(clippy::expect_used)]
pub fn require_shared_data_dir() -> PathBuf {
    shared_data_dir().expect("real data requested but ../shared/data (or $RDH_DATA_DIR) is missing")
}
