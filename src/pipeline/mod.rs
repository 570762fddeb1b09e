//! The whole pipeline on a recorded or synthetic sequence: read each raw frame triple, register
//! RGB and thermal into the depth camera's frame (`rdh-register`), find the people in the thermal
//! image (`rdh-mask`), resample onto the ideal pinhole camera ([`rdh_core::undistort`]), and
//! track with the SLAM core ([`crate::slam::SlamSystem`]) using only static pixels. The frames that become
//! keyframes also feed the dense map ([`crate::dense`], in its own thread), built from the final
//! keyframe poses at the end.
//! Outputs (TUM trajectories, `run.json`, the map files) are written by [`report`]. Frames come
//! from a sequence folder or a recorded bag ([`source`]).
//!
//! With the thermal mask off (`MaskSource::None`) the same code runs with no person pixels
//! removed: the plain ORB-SLAM2-style baseline, never a weakened tracker.

pub mod feature_strip;
pub mod map_files;
pub mod report;
pub mod resources;
pub mod settings;
pub mod source;
pub mod stop;

use crate::dense::worker::{DenseWorker, KeyframeImages};
use crate::dense::{DenseMap, DenseMapper, DenseSettings};
use crate::slam::{
    FeatureMask, FrameStats, LocalBaRecord, MappingStats, Pinhole, SlamSystem, Vocabulary,
};
use crate::slam::{LoopClosingSettings, LoopCounters, LoopEvent};
use anyhow::{bail, Context, Result};
use rdh_core::sequence::read_gray_png;
use rdh_core::trajectory_file::TrajectoryFormat;
use rdh_core::undistort::Undistorter;
use rdh_core::{Rig, Trajectory};
use rdh_mask::{MaskSettings, Masker, PERSON, STATIC, UNKNOWN};
use rdh_register::{RegisterOptions, Registrar};
use settings::{RunSettings, UnknownPolicy};
use source::{BagInput, FrameSource};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use stop::StopSignal;

/// Where the person mask of each frame comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum MaskSource {
    /// No mask: every pixel is static (the plain baseline).
    None,
    /// Person masks computed from the thermal image.
    Thermal,
    /// Masks read from `DIR/<depth file stem>.png` (255 = person), e.g. a synthetic sequence's
    /// true `mask/` folder, for ablations.
    Files(PathBuf),
}

/// What to run.
#[derive(Clone, Debug)]
pub struct RunConfig {
    /// The sequence folder, or a recorded bag (a ROS 1 `.bag`, an `.mcap`, a `.db3`, a ROS 2
    /// bag folder).
    pub sequence: PathBuf,
    /// How a bag is read: topics (unused for a folder).
    pub bag: BagInput,
    /// The rig; `None` = `SEQUENCE/calibration.yaml`.
    pub calibration: Option<PathBuf>,
    /// An `associate.py` file pairing a folder's colour and depth images; `None` = pair
    /// `rgb.txt` and `depth.txt` by time.
    pub associations: Option<PathBuf>,
    /// The trajectories are written as TUM, and also in this format when it is another.
    pub trajectory_format: TrajectoryFormat,
    /// Algorithm parameters.
    pub settings: RunSettings,
    /// Person masks.
    pub mask: MaskSource,
    /// Repeatable mode (local mapping synchronous); otherwise local mapping has its own thread.
    pub deterministic: bool,
    /// Use only the first N frames.
    pub max_frames: Option<usize>,
    /// Read and prepare every frame before tracking starts instead of beside it, so that the
    /// tracking timings measure the tracker alone (as ORB-SLAM2's examples time it); holds all
    /// prepared frames in memory (about 2.5 MB each at 512x424).
    pub preload: bool,
    /// The dense map's parameters; `None` = no dense map.
    pub dense: Option<DenseSettings>,
    /// Sparse-map files: a saved map to start from, where to save the final one.
    pub map_files: map_files::MapFiles,
    /// Frames drawn in the feature strip (`features.png`); 0 = none.
    pub feature_strip: usize,
    /// What to do with a frame that cannot be read or prepared.
    pub on_bad_frame: BadFramePolicy,
    /// Looked at between frames: once raised, the run reads no more frames and ends in good
    /// order (see [`stop`]).
    pub stop: Option<Arc<StopSignal>>,
}

impl RunConfig {
    /// What `rdhslam run SEQUENCE OUT` does by default: the input's own calibration, the
    /// built-in settings, the thermal mask, local mapping in its own thread, no dense map, no
    /// map file, damaged frames skipped.
    pub fn new(sequence: impl Into<PathBuf>) -> RunConfig {
        RunConfig {
            sequence: sequence.into(),
            bag: BagInput::default(),
            calibration: None,
            associations: None,
            trajectory_format: TrajectoryFormat::Tum,
            settings: RunSettings::default(),
            mask: MaskSource::Thermal,
            deterministic: false,
            max_frames: None,
            preload: false,
            dense: None,
            map_files: map_files::MapFiles::default(),
            feature_strip: 0,
            on_bad_frame: BadFramePolicy::Skip,
            stop: None,
        }
    }

    /// A stop was asked for (see [`RunConfig::stop`]).
    pub fn stop_requested(&self) -> bool {
        self.stop.as_ref().is_some_and(|s| s.is_requested())
    }
}

/// What a run does with a frame whose files cannot be read or decoded (or whose registration
/// or mask fails).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BadFramePolicy {
    /// Leave it out, as a dropped frame, and go on.
    #[default]
    Skip,
    /// End the run there, keeping the frames before it.
    Stop,
}

/// After this many unreadable frames in a row the input is taken to be wrong, not damaged: the
/// run ends there.
pub const MAX_BAD_FRAMES_IN_A_ROW: usize = 25;

/// A frame left out of a run.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SkippedFrame {
    /// Index in the associated sequence.
    pub index: usize,
    /// The frame's name (depth file stem, or a bag frame's stamp).
    pub name: Option<String>,
    /// Why: the error chain, naming the file.
    pub error: String,
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RunEnd {
    /// Every frame was read.
    Complete,
    /// A stop was asked for (a signal) before the last frame.
    Interrupted {
        /// The signal number, when a signal asked.
        signal: Option<i32>,
        /// A second request came: the dense map and the map file were not made.
        final_steps_skipped: bool,
    },
    /// A frame could not be read and the policy was [`BadFramePolicy::Stop`], or too many
    /// frames in a row could not be read.
    BadFrame {
        /// The frame's index.
        index: usize,
        /// Why.
        error: String,
    },
}

/// Told of a run's progress as it goes.
pub trait RunObserver {
    /// `done` of `total` frames have been handled (tracked or skipped).
    fn frame_done(&mut self, done: usize, total: usize);
    /// A frame was left out.
    fn frame_skipped(&mut self, _frame: &SkippedFrame) {}
    /// The rig is known and no frame is tracked yet; an error ends the run.
    fn run_started(&mut self, _rig: &Rig) -> Result<()> {
        Ok(())
    }
    /// A frame has been tracked (called before [`RunObserver::frame_done`]); an error ends the
    /// run.
    fn frame_tracked(&mut self, _frame: &TrackedFrame<'_>) -> Result<()> {
        Ok(())
    }
}

/// A frame just tracked, as an observer sees it.
pub struct TrackedFrame<'a> {
    /// Index in the associated sequence.
    pub index: usize,
    /// What the tracker was given.
    pub prepared: &'a PreparedFrame,
    /// What it made of it.
    pub stats: &'a FrameStats,
    /// The system, for the frame's pose, keypoints and the map.
    pub slam: &'a SlamSystem,
}

impl<F: FnMut(usize, usize)> RunObserver for F {
    fn frame_done(&mut self, done: usize, total: usize) {
        self(done, total)
    }
}

/// Per-stage time of the Rust side of one frame, ms.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct PipelineTimes {
    /// Reading and decoding the images.
    pub ms_load: f64,
    /// Registration into the depth frame.
    pub ms_register: f64,
    /// Person mask.
    pub ms_mask: f64,
    /// Resampling onto the pinhole camera.
    pub ms_undistort: f64,
}

/// One frame's record.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct FrameRecord {
    /// Index in the associated sequence.
    pub index: usize,
    /// Depth timestamp, seconds.
    pub timestamp: f64,
    /// Share of the depth frame masked as person.
    pub person_share: f64,
    /// Rust-side times.
    pub times: PipelineTimes,
    /// What the core did.
    pub slam: FrameStats,
}

/// Everything a run produced.
#[derive(Debug)]
pub struct RunOutput {
    /// Tracked frames with their final poses.
    pub camera_trajectory: Trajectory,
    /// Keyframes with their optimised poses.
    pub keyframe_trajectory: Trajectory,
    /// Per frame.
    pub frames: Vec<FrameRecord>,
    /// Local mapping counters.
    pub mapping: MappingStats,
    /// Every local bundle adjustment, in order.
    pub local_ba: Vec<LocalBaRecord>,
    /// The rig used.
    pub rig: Rig,
    /// The calibration file used.
    pub calibration: PathBuf,
    /// The dense map (`None` when not asked for).
    pub dense: Option<DenseMap>,
    /// Loops closed.
    pub loop_events: Vec<LoopEvent>,
    /// Loop closing counters.
    pub loop_counters: LoopCounters,
    /// The feature strip's frames (empty when none were asked for).
    pub strip: Vec<feature_strip::StripTile>,
    /// What pairing a bag's streams made (`None` for a folder).
    pub bag: Option<rdh_bag::PairingReport>,
    /// Frames the run was to handle (the sequence, or `max_frames` of it).
    pub frames_total: usize,
    /// Frames left out because they could not be read.
    pub skipped: Vec<SkippedFrame>,
    /// Why the run ended.
    pub end: RunEnd,
}

impl RunOutput {
    /// Frames handled: tracked or skipped.
    pub fn frames_done(&self) -> usize {
        self.frames.len() + self.skipped.len()
    }
}

/// A frame the reader could not prepare.
struct FrameFailure {
    name: Option<String>,
    error: anyhow::Error,
}

/// The SLAM input built from one RDH frame.
struct SlamInput {
    gray: Vec<u8>,
    depth: Vec<f32>,
    /// 255 = no features (person, no colour, or excluded unknown); 128 = unknown under the
    /// geometric check (features used, their points checked); 0 = static.
    mask: Vec<u8>,
    person_pixels: usize,
}

/// Run the pipeline; `observer` hears of each frame handled and each frame skipped.
pub fn run(config: &RunConfig, observer: &mut dyn RunObserver) -> Result<RunOutput> {
    let preparer = FramePreparer::open(config)?;
    config.map_files.check(config.dense.is_some())?;
    let total = preparer.len();
    let bag = preparer.bag_report().cloned();
    let rig = *preparer.rig();
    let calibration = preparer.calibration().to_path_buf();
    let mut slam = new_slam_system(config, &rig)?;
    observer.run_started(&rig)?;
    let mut sink = FrameSink::new(config, &rig, total)?;
    let mut skipped = Vec::new();
    let mut end = RunEnd::Complete;
    // Reading, registration and masking of the next frames run in their own thread while the
    // current one is tracked; frames arrive in order, so results do not depend on timing.
    std::thread::scope(|scope| -> Result<()> {
        let capacity = if config.preload {
            total.max(1)
        } else {
            PREFETCH
        };
        let (sender, receiver) =
            std::sync::mpsc::sync_channel::<Result<PreparedFrame, FrameFailure>>(capacity);
        let reader = scope.spawn(move || read_frames(preparer, config, total, &sender));
        if config.preload && reader.join().is_err() {
            bail!("internal: the frame reader panicked");
        }
        let mut bad_in_a_row = 0;
        for index in 0..total {
            if config.stop_requested() {
                end = interrupted(config);
                break;
            }
            let frame = match receiver.recv() {
                Ok(Ok(frame)) => frame,
                Ok(Err(failure)) => {
                    bad_in_a_row += 1;
                    match skip_or_stop(config, index, total, failure, bad_in_a_row) {
                        Ok(frame) => {
                            observer.frame_skipped(&frame);
                            skipped.push(frame);
                            observer.frame_done(index + 1, total);
                            continue;
                        }
                        Err(stop) => {
                            end = stop;
                            break;
                        }
                    }
                }
                // The reader ends early only when asked to stop.
                Err(_) if config.stop_requested() => {
                    end = interrupted(config);
                    break;
                }
                Err(_) => bail!("internal: the frame reader stopped early"),
            };
            bad_in_a_row = 0;
            sink.track(index, frame, &mut slam, observer)?;
            observer.frame_done(index + 1, total);
        }
        Ok(())
    })?;
    slam.finish().context("finishing local mapping")?;
    let skip_final_steps = config.stop.as_ref().is_some_and(|s| s.skip_final_steps());
    if !skip_final_steps {
        config.map_files.save_from(&mut slam)?;
    }
    let keyframe_trajectory = slam.keyframe_trajectory();
    let dense = match sink.dense_worker {
        Some(worker) if !skip_final_steps => Some(
            worker
                .finish()?
                .build(&keyframe_trajectory)
                .context("building the dense map")?,
        ),
        _ => None,
    };
    if let RunEnd::Interrupted {
        final_steps_skipped,
        ..
    } = &mut end
    {
        *final_steps_skipped = skip_final_steps;
    }
    Ok(RunOutput {
        camera_trajectory: slam.camera_trajectory(),
        keyframe_trajectory,
        frames: sink.frames,
        mapping: slam.mapping_stats(),
        local_ba: slam.local_ba_records(),
        rig,
        calibration,
        dense,
        loop_events: slam.loop_events(),
        loop_counters: slam.loop_counters(),
        strip: sink.strip,
        bag,
        frames_total: total,
        skipped,
        end,
    })
}

/// The reader thread: prepares the frames in order and sends them, until all are sent, a stop
/// is requested, tracking hung up, or a bad frame ends the run (`--on-bad-frame stop`).
fn read_frames(
    mut preparer: FramePreparer<'_>,
    config: &RunConfig,
    total: usize,
    sender: &std::sync::mpsc::SyncSender<Result<PreparedFrame, FrameFailure>>,
) {
    for index in 0..total {
        if config.stop_requested() {
            break;
        }
        let prepared = preparer.prepare(index).map_err(|error| FrameFailure {
            name: preparer.frame_name(index),
            error,
        });
        let stop_here = prepared.is_err() && config.on_bad_frame == BadFramePolicy::Stop;
        // A closed channel means tracking stopped early; nothing is left to do.
        if sender.send(prepared).is_err() || stop_here {
            break;
        }
    }
}

/// A frame that could not be prepared: skipped (`Ok`), or the end of the run (`Err`) under
/// `--on-bad-frame stop` or after too many bad frames in a row.
fn skip_or_stop(
    config: &RunConfig,
    index: usize,
    total: usize,
    failure: FrameFailure,
    bad_in_a_row: usize,
) -> std::result::Result<SkippedFrame, RunEnd> {
    let frame = SkippedFrame {
        index,
        name: failure.name,
        error: format!("{:#}", failure.error),
    };
    if config.on_bad_frame == BadFramePolicy::Stop
        || bad_in_a_row >= MAX_BAD_FRAMES_IN_A_ROW.min(total)
    {
        return Err(RunEnd::BadFrame {
            index,
            error: if bad_in_a_row > 1 {
                format!(
                    "{bad_in_a_row} frames in a row cannot be read (is the input or its \
                     calibration wrong?); the last: {}",
                    frame.error
                )
            } else {
                frame.error
            },
        });
    }
    Ok(frame)
}

/// Where each tracked frame goes: its record, the feature strip, the observer and, for a
/// keyframe, the dense map's thread.
struct FrameSink<'a> {
    config: &'a RunConfig,
    size: (usize, usize),
    frames: Vec<FrameRecord>,
    strip_at: Vec<usize>,
    strip_undistorter: Option<Undistorter>,
    strip: Vec<feature_strip::StripTile>,
    dense_worker: Option<DenseWorker>,
}

impl<'a> FrameSink<'a> {
    fn new(config: &'a RunConfig, rig: &Rig, total: usize) -> Result<Self> {
        let size = (rig.depth.width, rig.depth.height);
        let dense_worker = match &config.dense {
            Some(settings) => Some(DenseWorker::spawn(
                DenseMapper::new(settings.clone(), pinhole(rig), size.0, size.1)?,
                Undistorter::new(&rig.depth)?,
            )?),
            None => None,
        };
        let strip_at = feature_strip::strip_frames(total, config.feature_strip);
        let strip_undistorter = if strip_at.is_empty() {
            None
        } else {
            Some(Undistorter::new(&rig.depth)?)
        };
        Ok(Self {
            config,
            size,
            frames: Vec::with_capacity(total),
            strip: Vec::with_capacity(strip_at.len()),
            strip_at,
            strip_undistorter,
            dense_worker,
        })
    }

    /// Track frame `index` and hand it on.
    fn track(
        &mut self,
        index: usize,
        frame: PreparedFrame,
        slam: &mut SlamSystem,
        observer: &mut dyn RunObserver,
    ) -> Result<()> {
        let (width, height) = self.size;
        let stats = frame
            .track(slam)
            .with_context(|| format!("tracking frame {index}"))?;
        if let (true, Some(undistorter)) = (
            self.strip_at.contains(&index),
            self.strip_undistorter.as_ref(),
        ) {
            let person = match &frame.person {
                Some(p) => Some(undistorter.labels(p.clone())?),
                None => None,
            };
            self.strip.push(feature_strip::capture_tile(
                index,
                self.size,
                &frame.input.gray,
                person.as_deref(),
                slam.last_frame_keypoints(),
                &self.config.settings.orb,
            )?);
        }
        observer
            .frame_tracked(&TrackedFrame {
                index,
                prepared: &frame,
                stats: &stats,
                slam,
            })
            .with_context(|| format!("observing frame {index}"))?;
        self.frames.push(FrameRecord {
            index,
            timestamp: frame.timestamp,
            person_share: frame.input.person_pixels as f64 / (width * height) as f64,
            times: frame.times,
            slam: stats,
        });
        if let (Some(worker), true) = (self.dense_worker.as_mut(), stats.keyframe) {
            worker
                .capture(KeyframeImages {
                    timestamp: frame.timestamp,
                    rdh: frame.rdh,
                    person: frame.person,
                    depth: frame.input.depth,
                })
                .with_context(|| format!("dense cloud of keyframe {index}"))?;
        }
        Ok(())
    }
}

fn interrupted(config: &RunConfig) -> RunEnd {
    RunEnd::Interrupted {
        signal: config.stop.as_ref().and_then(|s| s.signal()),
        final_steps_skipped: false,
    }
}

/// The rig, its file and the opened frames of a run.
pub(crate) struct Inputs {
    pub(crate) calibration: PathBuf,
    pub(crate) rig: Rig,
    pub(crate) source: Box<dyn FrameSource>,
}

/// A thermal mask needs a thermal camera.
fn check_thermal(config: &RunConfig, rig: &Rig, calibration: &Path) -> Result<()> {
    if config.mask == MaskSource::Thermal && rig.thermal.is_none() {
        bail!(
            "{}: the rig has no thermal camera, so there is no thermal mask; run with \
             --no-thermal-mask",
            calibration.display()
        );
    }
    Ok(())
}

pub(crate) fn open_inputs(config: &RunConfig) -> Result<Inputs> {
    let calibration = source::calibration_of(&config.sequence, config.calibration.as_deref())?;
    let rig = Rig::read(&calibration)
        .with_context(|| format!("reading the rig calibration {}", calibration.display()))?;
    let needs_thermal = config.mask == MaskSource::Thermal;
    check_thermal(config, &rig, &calibration)?;
    let source = source::open_source(
        &config.sequence,
        &rig,
        &config.bag,
        needs_thermal,
        config.associations.as_deref(),
    )?;
    if source.is_empty() {
        bail!("{}: no associated frames", config.sequence.display());
    }
    Ok(Inputs {
        calibration,
        rig,
        source,
    })
}

/// The ideal pinhole camera the SLAM core and the dense map see.
pub(crate) fn pinhole(rig: &Rig) -> Pinhole {
    Pinhole {
        fx: rig.depth.fx,
        fy: rig.depth.fy,
        cx: rig.depth.cx,
        cy: rig.depth.cy,
    }
}

/// Frames read and prepared ahead of tracking.
const PREFETCH: usize = 3;

/// One frame made ready for tracking.
/// One frame as the tracker takes it: registered, masked and undistorted.
pub struct PreparedFrame {
    timestamp: f64,
    rdh: rdh_core::RdhFrame,
    person: Option<Vec<u8>>,
    input: SlamInput,
    times: PipelineTimes,
}

impl PreparedFrame {
    /// The depth image's timestamp, seconds.
    pub fn timestamp(&self) -> f64 {
        self.timestamp
    }

    /// The RDH frame: colour, depth and thermal in the depth camera's frame (before
    /// undistortion).
    pub fn rdh(&self) -> &rdh_core::RdhFrame {
        &self.rdh
    }

    /// Per depth pixel 255 person, 128 unknown, 0 static, when the run has a mask.
    pub fn person_mask(&self) -> Option<&[u8]> {
        self.person.as_deref()
    }

    /// Pixels marked as people.
    pub fn person_pixels(&self) -> usize {
        self.input.person_pixels
    }

    /// The tracker's grey image (undistorted, the depth frame's pinhole), row-major.
    pub fn tracker_gray(&self) -> &[u8] {
        &self.input.gray
    }

    /// The tracker's depth in metres (undistorted), 0 = none.
    pub fn tracker_depth(&self) -> &[f32] {
        &self.input.depth
    }

    /// The tracker's feature mask (undistorted): `MaskValue` per pixel.
    pub fn feature_mask(&self) -> &[u8] {
        &self.input.mask
    }

    /// How long reading, registration, masking and undistortion took.
    pub fn times(&self) -> PipelineTimes {
        self.times
    }

    /// Track this frame (the undistorted grey image, depth in metres and the feature mask).
    pub fn track(&self, slam: &mut SlamSystem) -> Result<FrameStats, crate::slam::SlamError> {
        slam.track(
            &self.input.gray,
            &self.input.depth,
            Some(FeatureMask {
                values: &self.input.mask,
                person_in_view: self.input.person_pixels > 0,
            }),
            self.timestamp,
        )
    }
}

/// The frames of a run's input (a sequence folder or a bag) turned into tracker input exactly
/// as [`run`] does: read, registered into the depth frame, masked, undistorted.
pub struct FramePreparer<'a> {
    preparer: Preparer<'a>,
    rig: Rig,
    calibration: PathBuf,
    len: usize,
}

impl<'a> FramePreparer<'a> {
    /// Open `config`'s input and rig (errors name the file).
    pub fn open(config: &'a RunConfig) -> Result<Self> {
        let Inputs {
            calibration,
            rig,
            source,
        } = open_inputs(config)?;
        Self::from_source(config, source, rig, calibration)
    }

    /// Prepare the frames of any [`FrameSource`] (a camera driver, another file layout) with
    /// `rig`, as `config` says; `calibration` names the rig's file in errors.
    pub fn from_source(
        config: &'a RunConfig,
        source: Box<dyn FrameSource>,
        rig: Rig,
        calibration: PathBuf,
    ) -> Result<Self> {
        check_thermal(config, &rig, &calibration)?;
        let len = config
            .max_frames
            .map_or(source.len(), |n| n.min(source.len()));
        let preparer = Preparer::new(config, source, &rig, &calibration)?;
        Ok(FramePreparer {
            preparer,
            rig,
            calibration,
            len,
        })
    }

    /// Frames to run (the input's, at most `max_frames`).
    pub fn len(&self) -> usize {
        self.len
    }

    /// No frames.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The rig.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    /// The rig's calibration file.
    pub fn calibration(&self) -> &Path {
        &self.calibration
    }

    /// How a bag's messages were paired into frames (bags only).
    pub fn bag_report(&self) -> Option<&rdh_bag::PairingReport> {
        self.preparer.source.bag_report()
    }

    /// The file name (without extension) of frame `index`, when the input has one.
    pub fn frame_name(&self, index: usize) -> Option<String> {
        self.preparer.source.frame_name(index)
    }

    /// Prepare frame `index`.
    pub fn prepare(&mut self, index: usize) -> Result<PreparedFrame> {
        self.preparer.prepare(index)
    }
}

/// The SLAM system as [`run`] sets it up for `config` and `rig`: settings for the undistorted
/// depth camera, the vocabulary, loop closing, and the map file to start from.
pub fn new_slam_system(config: &RunConfig, rig: &Rig) -> Result<SlamSystem> {
    let camera = pinhole(rig);
    let slam_settings = config.settings.slam_settings(
        camera,
        rig.depth.width,
        rig.depth.height,
        config.deterministic,
    );
    let mut slam = SlamSystem::new(&slam_settings)?;
    let vocabulary_file = &config.settings.vocabulary;
    let vocabulary = Vocabulary::load(vocabulary_file).with_context(|| {
        format!(
            "settings key Vocabulary.file: cannot load the vocabulary {}",
            vocabulary_file.display()
        )
    })?;
    slam.set_vocabulary(&vocabulary)?;
    slam.configure_loop_closing(&LoopClosingSettings {
        enabled: config.settings.loop_closing,
        global_bundle_adjustment: config.settings.global_bundle_adjustment,
        ..LoopClosingSettings::default()
    })?;
    config.map_files.load_into(&mut slam)?;
    Ok(slam)
}

/// Everything that turns a raw frame into SLAM input: reading, registration, mask, resampling.
pub(crate) struct Preparer<'a> {
    config: &'a RunConfig,
    source: Box<dyn FrameSource>,
    registrar: Registrar,
    masker: Option<Masker>,
    /// Registered radiometric counts, for rigs whose thermal images are 16-bit.
    counts: Option<rdh_core::image::Image<u16>>,
    undistorter: Undistorter,
}

impl<'a> Preparer<'a> {
    pub(crate) fn new(
        config: &'a RunConfig,
        source: Box<dyn FrameSource>,
        rig: &Rig,
        calibration: &Path,
    ) -> Result<Self> {
        let options = RegisterOptions {
            hole_fill: config.settings.depth_hole_fill,
            ..RegisterOptions::default()
        };
        let registrar = Registrar::new(rig, &options)
            .with_context(|| format!("{}: cannot register with this rig", calibration.display()))?;
        let masker = if config.mask == MaskSource::Thermal {
            let settings = MaskSettings {
                unknown_policy: config.settings.unknown,
                ..MaskSettings::default()
            };
            Some(Masker::new(rig, &settings).with_context(|| {
                format!("{}: cannot build the thermal mask", calibration.display())
            })?)
        } else {
            None
        };
        Ok(Preparer {
            config,
            source,
            registrar,
            masker,
            counts: rig
                .has_radiometric_thermal()
                .then(|| rdh_core::image::Image::new(0, 0, 1)),
            undistorter: Undistorter::new(&rig.depth)?,
        })
    }

    pub(crate) fn prepare(&mut self, index: usize) -> Result<PreparedFrame> {
        let mut times = PipelineTimes::default();
        let t = std::time::Instant::now();
        let raw = self.source.load(index)?;
        times.ms_load = ms(t);
        let t = std::time::Instant::now();
        let rdh = match self.counts.as_mut() {
            Some(counts) => self.registrar.register_radiometric(&raw, counts),
            None => self.registrar.register(&raw),
        }
        .with_context(|| format!("registering frame {index}"))?;
        times.ms_register = ms(t);
        let t = std::time::Instant::now();
        let frame = (&rdh, self.counts.as_ref());
        let person = person_mask(
            self.config,
            self.source.as_ref(),
            index,
            frame,
            &mut self.masker,
        )?;
        times.ms_mask = ms(t);
        let t = std::time::Instant::now();
        let input = slam_input(
            &rdh,
            person.as_deref(),
            self.config.settings.unknown,
            &self.undistorter,
        )?;
        times.ms_undistort = ms(t);
        Ok(PreparedFrame {
            timestamp: raw.timestamp,
            rdh,
            person,
            input,
            times,
        })
    }
}

pub(crate) fn ms(t: std::time::Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// Per depth pixel: 255 person, 128 unknown (no thermal coverage), 0 static; `None` = no mask.
fn person_mask(
    config: &RunConfig,
    source: &dyn FrameSource,
    index: usize,
    (rdh, counts): (&rdh_core::RdhFrame, Option<&rdh_core::image::Image<u16>>),
    masker: &mut Option<Masker>,
) -> Result<Option<Vec<u8>>> {
    match &config.mask {
        MaskSource::None => Ok(None),
        MaskSource::Files(dir) => {
            let stem = source.frame_name(index).unwrap_or_default();
            let path = dir.join(format!("{stem}.png"));
            let mask = read_gray_png(&path)?;
            if (mask.width, mask.height) != (rdh.depth.width, rdh.depth.height) {
                bail!(
                    "{}: mask is {}x{}, the depth frame {}x{}",
                    path.display(),
                    mask.width,
                    mask.height,
                    rdh.depth.width,
                    rdh.depth.height
                );
            }
            Ok(Some(mask.data))
        }
        MaskSource::Thermal => {
            let masker = masker
                .as_mut()
                .context("internal: thermal mask requested without a masker")?;
            let m = match counts {
                Some(counts) => masker.compute_radiometric(rdh, counts),
                None => masker.compute(rdh),
            }
            .with_context(|| format!("thermal mask of frame {index}"))?;
            Ok(Some(m.mask.data))
        }
    }
}

/// Edge of the window over which colour holes are filled and judged, pixels.
const HOLE_WINDOW: i32 = 5;
/// A pixel is usable when at least this share of its window has colour.
const MIN_VALID_SHARE: f32 = 0.5;

fn slam_input(
    rdh: &rdh_core::RdhFrame,
    person: Option<&[u8]>,
    unknown: UnknownPolicy,
    undistorter: &Undistorter,
) -> Result<SlamInput> {
    let (w, h) = (rdh.rgb.width, rdh.rgb.height);
    let gray: Vec<f32> = rdh
        .rgb
        .data
        .chunks_exact(3)
        .zip(&rdh.rgb_valid.data)
        .map(|(p, &v)| {
            if v == 255 {
                (0.299 * p[0] as f32) + (0.587 * p[1] as f32) + (0.114 * p[2] as f32)
            } else {
                0.0
            }
        })
        .collect();
    let valid: Vec<f32> = rdh
        .rgb_valid
        .data
        .iter()
        .map(|&v| f32::from(v == 255))
        .collect();
    // Depth holes leave isolated pixels without colour; left black they would be corners, and
    // masking each one would forbid almost every keypoint patch. Normalised convolution fills
    // them from their neighbours; only areas mostly without colour are blocked.
    let sum = box_mean(&gray, w, h)?;
    let share = box_mean(&valid, w, h)?;
    let mut gray_filled = vec![0u8; w * h];
    let mut usable = vec![0u8; w * h];
    for i in 0..w * h {
        let g = if valid[i] > 0.0 {
            gray[i]
        } else if share[i] > 0.0 {
            sum[i] / share[i]
        } else {
            0.0
        };
        gray_filled[i] = g.round().clamp(0.0, 255.0) as u8;
        usable[i] = usable_value(if share[i] >= MIN_VALID_SHARE {
            STATIC
        } else {
            PERSON
        });
    }
    let mut person_pixels = 0;
    if let Some(person) = person {
        for (u, &p) in usable.iter_mut().zip(person) {
            person_pixels += usize::from(p == PERSON);
            if p == PERSON || (p == UNKNOWN && unknown == UnknownPolicy::Exclude) {
                *u = usable_value(PERSON);
            } else if p == UNKNOWN
                && unknown == UnknownPolicy::GeometricCheck
                && *u == usable_value(STATIC)
            {
                *u = usable_value(UNKNOWN);
            }
        }
    }
    // The usable map (not the tracker's mask) is resampled: pixels mapped from outside the
    // image come back 0, which reads as PERSON (no keypoints).
    let usable = undistorter.labels(usable)?;
    Ok(SlamInput {
        gray: undistorter.gray(gray_filled)?,
        depth: undistorter.depth(rdh.depth.data.clone())?,
        mask: usable.iter().map(|&v| usable_value(v)).collect(),
        person_pixels,
    })
}

/// The tracker's mask value `label` (rdh_mask's PERSON, UNKNOWN, STATIC) as the usable map
/// holds it, and back: PERSON - `label`.
fn usable_value(label: u8) -> u8 {
    PERSON - label
}

/// Mean over a HOLE_WINDOW square (cv::blur, border reflected).
fn box_mean(values: &[f32], w: usize, h: usize) -> Result<Vec<f32>> {
    use opencv::core::{Mat, Point, Size, BORDER_REFLECT};
    let src = rdh_core::Image::from_vec(w, h, 1, values.to_vec())?.to_mat()?;
    let mut dst = Mat::default();
    opencv::imgproc::blur(
        &src,
        &mut dst,
        Size::new(HOLE_WINDOW, HOLE_WINDOW),
        Point::new(-1, -1),
        BORDER_REFLECT,
    )
    .context("cv::blur")?;
    Ok(rdh_core::Image::<f32>::from_mat(&dst)?.data)
}

/// The TUM file names of a run folder.
pub fn camera_trajectory_path(out: &Path) -> PathBuf {
    out.join("CameraTrajectory.txt")
}
