//! The sparse-map files of a run: a saved map to start from (`--load-map`, localising in it,
//! optionally mapping on with `--keep-mapping`) and where to save the final map (`--save-map`).
//! The format is the SLAM core's (see [`crate::slam::SlamSystem::save_map`]).

use crate::slam::SlamSystem;
use anyhow::{bail, Context, Result};
use std::path::PathBuf;

/// Map files of a run.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct MapFiles {
    /// Start from this saved map: tracking relocalises in it instead of starting a new map.
    pub load: Option<PathBuf>,
    /// With `load`: keep mapping (new keyframes and points, local mapping) instead of only
    /// localising in the fixed loaded map.
    pub keep_mapping: bool,
    /// Save the final map here (atomically).
    pub save: Option<PathBuf>,
}

impl MapFiles {
    /// Whether the run only localises in a fixed loaded map (no keyframes are made).
    pub fn localisation_only(&self) -> bool {
        self.load.is_some() && !self.keep_mapping
    }

    /// Refuse combinations that cannot work, before any frame is read.
    pub(super) fn check(&self, dense_map: bool) -> Result<()> {
        if self.keep_mapping && self.load.is_none() {
            bail!("--keep-mapping needs --load-map FILE (a new map is always mapped)");
        }
        if self.localisation_only() && dense_map {
            bail!(
                "--load-map without --keep-mapping only localises in the loaded map and makes no \
                 keyframes, so there is no dense map to build: add --no-map (or --keep-mapping)"
            );
        }
        Ok(())
    }

    /// Load the map to start from into `slam` (after its vocabulary, before the first frame).
    pub(super) fn load_into(&self, slam: &mut SlamSystem) -> Result<()> {
        if let Some(path) = &self.load {
            slam.load_map(path, self.keep_mapping)
                .with_context(|| format!("loading the map {}", path.display()))?;
        }
        Ok(())
    }

    /// Save the final map of `slam` where asked.
    pub(super) fn save_from(&self, slam: &mut SlamSystem) -> Result<()> {
        if let Some(path) = &self.save {
            slam.save_map(path)
                .with_context(|| format!("saving the map to {}", path.display()))?;
        }
        Ok(())
    }
}
