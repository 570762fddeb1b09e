//! Saving and loading the sparse map (`rdhslam run --save-map` / `--load-map`).
//!
//! The format is defined and parsed in C++ (`cpp/include/rdh/map/map_io.h`: magic bytes,
//! format version, little-endian fields, counts, an FNV-1a checksum); it records the camera,
//! the ORB pyramid and the vocabulary the map was built with and refuses to load into a system
//! with others. This side does the file I/O: the bytes are written to a temporary sibling,
//! synced and renamed, so an interrupted save never leaves a half-written map.

use super::system::SlamSystem;
use super::SlamError;
use rdh_core::atomic::write_atomic;
use rdh_core::CoreError;
use std::path::Path;

impl SlamSystem {
    /// Write the map to `path` (atomically), after local mapping has caught up. Errors: the
    /// file cannot be written.
    pub fn save_map(&mut self, path: &Path) -> Result<(), SlamError> {
        let bytes = self.inner.pin_mut().save_map()?;
        write_atomic(path, &bytes)?;
        Ok(())
    }

    /// Load a map saved by [`SlamSystem::save_map`], before the first frame and after
    /// [`SlamSystem::set_vocabulary`]. Tracking then starts lost and relocalises in the loaded
    /// map (it never starts a new one). With `keep_mapping` false the map stays fixed: the
    /// tracker only localises and makes no keyframes; with it true mapping continues.
    /// Errors (each naming the file): unreadable; not a map file; another format version;
    /// truncated; corrupt (checksum, counts or references); made with another camera, ORB
    /// pyramid or vocabulary; called after the first frame.
    pub fn load_map(&mut self, path: &Path, keep_mapping: bool) -> Result<(), SlamError> {
        let bytes = std::fs::read(path).map_err(|e| CoreError::io(path, e))?;
        let name = path.display().to_string();
        self.inner.pin_mut().load_map(&bytes, &name, keep_mapping)?;
        Ok(())
    }
}
