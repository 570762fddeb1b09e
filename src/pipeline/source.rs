//! Where a run's frames come from: a sequence folder, or a recorded bag read streaming
//! (`rdh-bag`). Both give the same [`RawFrame`]s in time order, so everything after reading
//! is one code path.

use anyhow::{bail, Context, Result};
use rdh_bag::decode::ThermalScale;
use rdh_bag::{BagFrames, FrameOptions, PairingReport, Topics};
use rdh_core::{RawFrame, Rig, Sequence, SequenceOptions};
use std::path::{Path, PathBuf};

/// Associated frames in time order.
pub trait FrameSource: Send {
    /// Number of frames.
    fn len(&self) -> usize;
    /// True when there are none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Frame `index`. A streaming source accepts increasing indices only and reads past the
    /// frames skipped.
    fn load(&mut self, index: usize) -> Result<RawFrame>;
    /// The depth timestamp of frame `index`, seconds.
    fn timestamp(&self, index: usize) -> Option<f64>;
    /// The frame's name: the stem of its depth file (folders), or the stamp with six decimals
    /// (bags, the name `rdhslam import` gives its files). Per-frame files such as masks are
    /// found by it.
    fn frame_name(&self, index: usize) -> Option<String>;
    /// What pairing a bag's streams made (counts of unpaired messages, damage); `None` for
    /// a folder.
    fn bag_report(&self) -> Option<&PairingReport> {
        None
    }
}

impl FrameSource for Sequence {
    fn len(&self) -> usize {
        Sequence::len(self)
    }
    fn load(&mut self, index: usize) -> Result<RawFrame> {
        Ok(Sequence::load(self, index)?)
    }
    fn timestamp(&self, index: usize) -> Option<f64> {
        self.frames.get(index).map(|f| f.timestamp)
    }
    fn frame_name(&self, index: usize) -> Option<String> {
        self.frames
            .get(index)
            .and_then(|f| f.depth.file_stem())
            .map(|s| s.to_string_lossy().into_owned())
    }
}

impl FrameSource for BagFrames {
    fn len(&self) -> usize {
        BagFrames::len(self)
    }
    fn load(&mut self, index: usize) -> Result<RawFrame> {
        Ok(self.frame(index)?)
    }
    fn timestamp(&self, index: usize) -> Option<f64> {
        self.plan().get(index).map(|f| f.timestamp)
    }
    fn frame_name(&self, index: usize) -> Option<String> {
        self.plan().get(index).map(|f| f.name.clone())
    }
    fn bag_report(&self) -> Option<&PairingReport> {
        Some(self.report())
    }
}

/// How a recorded bag is read (unused for a sequence folder).
#[derive(Clone, Debug, PartialEq)]
pub struct BagInput {
    /// The colour, depth and thermal topics.
    pub topics: Topics,
    /// Kelvin per count of `mono16` (radiometric) thermal images.
    pub thermal_kelvin_per_count: f64,
}

impl Default for BagInput {
    fn default() -> Self {
        BagInput {
            topics: Topics::default(),
            thermal_kelvin_per_count: 0.01,
        }
    }
}

/// The rig file of an input: `calibration` when given, else the folder's `calibration.yaml`
/// (a sequence folder, or a ROS 2 bag folder). A bag file carries none.
pub fn calibration_of(input: &Path, calibration: Option<&Path>) -> Result<PathBuf> {
    if let Some(c) = calibration {
        return Ok(c.to_path_buf());
    }
    if input.is_file() && rdh_bag::is_bag(input) {
        bail!(
            "{}: a bag holds no rig calibration: give --calibration FILE (a skeleton from the \
             bag's CameraInfo: `rdhslam import BAG SEQ --write-calibration`, completed by \
             `rdhslam calibrate`)",
            input.display()
        );
    }
    Ok(rdh_core::calibration::calibration_path(input))
}

/// Open the frames of `input`, a sequence folder or a bag, for `rig`; a folder's colour and
/// depth images are paired by `associations` when given (an `associate.py` file).
pub fn open_source(
    input: &Path,
    rig: &Rig,
    bag: &BagInput,
    require_thermal: bool,
    associations: Option<&Path>,
) -> Result<Box<dyn FrameSource>> {
    let max_time_diff = SequenceOptions::default().max_time_diff;
    if rdh_bag::is_bag(input) {
        if let Some(a) = associations {
            bail!(
                "{}: an association file pairs the images of a sequence folder; a bag's \
                 streams are paired by time (drop --associations {})",
                input.display(),
                a.display()
            );
        }
        if require_thermal && bag.topics.thermal.is_none() {
            bail!(
                "{}: the thermal mask needs the thermal stream: name its topic with \
                 --thermal-topic (`rdhslam bag info BAG` lists the topics), or run with \
                 --no-thermal-mask",
                input.display()
            );
        }
        let options = FrameOptions {
            topics: bag.topics.clone(),
            max_time_diff,
            depth_factor: rig.depth_factor,
            thermal_scale: rig.thermal.map(|t| ThermalScale {
                kelvin_per_count: bag.thermal_kelvin_per_count,
                temp_min: t.temp_min,
                temp_max: t.temp_max,
                polarity: t.polarity,
            }),
            thermal_counts: rig.has_radiometric_thermal(),
            sizes: Some(rdh_bag::frames::ImageSizes::of(rig)),
        };
        let frames = BagFrames::open(input, &options, &mut |_| {})
            .with_context(|| format!("opening bag {}", input.display()))?;
        return Ok(Box::new(frames));
    }
    let options = SequenceOptions {
        require_thermal,
        max_time_diff,
    };
    let sequence = match associations {
        Some(a) => Sequence::open_associated(input, a, &options),
        None => Sequence::open(input, &options),
    }
    .with_context(|| format!("opening sequence {}", input.display()))?;
    Ok(Box::new(sequence))
}
