//! Frames from a bag: the colour, depth and (optional) thermal topics paired by their header
//! stamps, then read streaming.
//!
//! Opening reads the bag once for the stamps only (the first bytes of each message): the
//! streams are sorted by stamp and paired exactly as a sequence folder's lists are
//! ([`rdh_core::sequence::associate_unique`]: depth is the reference, nearest partner within
//! the maximum difference, each message used once), so a bag and the folder `import` writes
//! from it give the same frames. Reading then goes through the bag a second time and keeps
//! only the messages of frames not yet handed out, so memory is the few messages between a
//! frame's first and last part, whatever the bag's length; what grows is the stamp index, 24
//! bytes per image message.
//!
//! A damaged bag (cut short) gives the frames whose messages all lie before the damage; the
//! damage is reported in [`PairingReport::damage`].

use crate::decode::{self, ThermalScale, COMPRESSED_TYPE, IMAGE_TYPE};
use crate::error::{BagError, Result};
use crate::reader::{BagReader, RawMessage, TopicInfo};
use rdh_core::sequence::associate_unique;
use rdh_core::RawFrame;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Bytes kept of each message while indexing: headers, image layouts, the start of a PNG or
/// JPEG (enough for its size).
pub const INDEX_PREFIX: usize = 4096;

/// iai_kinect2's full-resolution colour topic.
pub const DEFAULT_RGB_TOPIC: &str = "/kinect2/hd/image_color";
/// iai_kinect2's rectified depth topic (512x424, 16UC1 millimetres).
pub const DEFAULT_DEPTH_TOPIC: &str = "/kinect2/sd/image_depth_rect";

/// The topics a rig records.
#[derive(Debug, Clone, PartialEq)]
pub struct Topics {
    /// Colour images.
    pub rgb: String,
    /// Depth images.
    pub depth: String,
    /// Thermal images (none for an RGB-D bag).
    pub thermal: Option<String>,
}

impl Default for Topics {
    fn default() -> Self {
        Topics {
            rgb: DEFAULT_RGB_TOPIC.into(),
            depth: DEFAULT_DEPTH_TOPIC.into(),
            thermal: None,
        }
    }
}

/// The `camera_info` topic beside an image topic (`/kinect2/hd/image_color` ->
/// `/kinect2/hd/camera_info`), as camera drivers name it.
pub fn camera_info_topic(image_topic: &str) -> String {
    let base = image_topic
        .strip_suffix("/compressed")
        .or_else(|| image_topic.strip_suffix("/compressedDepth"))
        .unwrap_or(image_topic);
    match base.rfind('/') {
        Some(i) => format!("{}/camera_info", &base[..i]),
        None => "camera_info".into(),
    }
}

/// How to read frames from a bag.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameOptions {
    /// Which topics.
    pub topics: Topics,
    /// Largest stamp difference of paired images, seconds.
    pub max_time_diff: f64,
    /// Depth units per metre of the frames handed out (the rig's `depth_factor`).
    pub depth_factor: f64,
    /// How `mono16` thermal counts become grey (from the rig); `None` refuses them.
    pub thermal_scale: Option<ThermalScale>,
    /// Keep `mono16` thermal as radiometric counts (a `radiometric16` rig) and refuse 8-bit.
    pub thermal_counts: bool,
    /// Sizes the images must have (the rig's).
    pub sizes: Option<ImageSizes>,
}

/// Image sizes `(width, height)` a rig expects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageSizes {
    /// Colour.
    pub rgb: (usize, usize),
    /// Depth.
    pub depth: (usize, usize),
    /// Thermal, when the rig has the camera.
    pub thermal: Option<(usize, usize)>,
}

impl ImageSizes {
    /// The sizes of a rig.
    pub fn of(rig: &rdh_core::Rig) -> ImageSizes {
        ImageSizes {
            rgb: (rig.rgb.width, rig.rgb.height),
            depth: (rig.depth.width, rig.depth.height),
            thermal: rig.thermal.map(|t| (t.camera.width, t.camera.height)),
        }
    }
}

/// Counts of one image stream.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct StreamCounts {
    /// The topic.
    pub topic: String,
    /// Its messages (before any damage).
    pub messages: usize,
    /// Messages that are part of a frame.
    pub paired: usize,
    /// Messages left without a partner (for depth: frames dropped).
    pub unpaired: usize,
}

/// What pairing made of a bag.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct PairingReport {
    /// The bag.
    pub bag: String,
    /// Its container kind.
    pub kind: String,
    /// Messages read (all topics).
    pub messages: usize,
    /// Frames formed.
    pub frames: usize,
    /// The depth stream (the reference).
    pub depth: StreamCounts,
    /// The colour stream.
    pub rgb: StreamCounts,
    /// The thermal stream, when read.
    pub thermal: Option<StreamCounts>,
    /// Largest stamp difference of paired images, seconds.
    pub max_time_diff: f64,
    /// Where and how the bag is damaged, when it is.
    pub damage: Option<String>,
}

/// One message of an image stream in the index.
#[derive(Debug, Clone, Copy)]
struct Entry {
    stamp: f64,
    message: usize,
    ordinal: usize,
}

/// The messages that make one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedFrame {
    /// The depth stamp, seconds.
    pub timestamp: f64,
    /// Stamp text of the depth message (for file names).
    pub name: String,
    depth: (usize, usize),
    rgb: (usize, usize),
    thermal: Option<(usize, usize)>,
}

/// What the index pass saw of each topic.
#[derive(Debug, Clone, Default)]
pub struct TopicSummary {
    /// The topic.
    pub info: Option<TopicInfo>,
    /// Messages.
    pub count: usize,
}

/// The topics a bag has, for error messages: `name (type, N messages)`.
pub fn list_topics(topics: &[(TopicInfo, usize)]) -> String {
    if topics.is_empty() {
        return "none".into();
    }
    topics
        .iter()
        .map(|(t, n)| format!("{} ({}, {n} messages)", t.name, t.msg_type))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Frames of a bag, read in order.
pub struct BagFrames {
    path: PathBuf,
    options: FrameOptions,
    plan: Vec<PlannedFrame>,
    /// Message index -> (frame, which stream).
    wanted: HashMap<usize, usize>,
    pending: HashMap<usize, RawMessage>,
    reader: Option<BagReader>,
    next: usize,
    report: PairingReport,
    total_messages: usize,
    topic_info: [Option<TopicInfo>; 3],
}

const DEPTH: usize = 0;
const RGB: usize = 1;
const THERMAL: usize = 2;

impl BagFrames {
    /// Index the bag and pair its streams; `progress` is called with the messages read.
    pub fn open(
        path: &Path,
        options: &FrameOptions,
        progress: &mut dyn FnMut(usize),
    ) -> Result<BagFrames> {
        let mut reader = BagReader::open_headers(path, INDEX_PREFIX)?;
        let kind = reader.kind().as_str().to_string();
        let names: [Option<&str>; 3] = [
            Some(options.topics.depth.as_str()),
            Some(options.topics.rgb.as_str()),
            options.topics.thermal.as_deref(),
        ];
        let mut streams: [Vec<Entry>; 3] = Default::default();
        let mut counts: HashMap<usize, usize> = HashMap::new();
        let mut damage = None;
        loop {
            let m = match reader.next_message() {
                Ok(Some(m)) => m,
                Ok(None) => break,
                Err(e @ BagError::Damaged { .. }) => {
                    damage = Some(e.to_string());
                    break;
                }
                Err(e) => return Err(e),
            };
            let ordinal = {
                let c = counts.entry(m.topic).or_insert(0);
                *c += 1;
                *c - 1
            };
            let topic = &reader.topics()[m.topic];
            if let Some(s) = names.iter().position(|n| *n == Some(topic.name.as_str())) {
                if topic.msg_type != IMAGE_TYPE && topic.msg_type != COMPRESSED_TYPE {
                    return Err(BagError::Topic {
                        path: path.to_path_buf(),
                        message: format!(
                            "topic {} is {}, not an image topic ({IMAGE_TYPE} or {COMPRESSED_TYPE})",
                            topic.name, topic.msg_type
                        ),
                    });
                }
                let header =
                    crate::msg::decode_header(&m.data, topic.serialization).map_err(|e| {
                        BagError::Message {
                            path: path.to_path_buf(),
                            topic: topic.name.clone(),
                            index: ordinal,
                            message: e,
                        }
                    })?;
                streams[s].push(Entry {
                    stamp: header.seconds(),
                    message: m.index,
                    ordinal,
                });
            }
            if m.index % 64 == 0 {
                progress(m.index + 1);
            }
        }
        let total_messages = reader.messages_read();
        progress(total_messages);
        let topics: Vec<(TopicInfo, usize)> = reader
            .topics()
            .iter()
            .enumerate()
            .map(|(i, t)| (t.clone(), counts.get(&i).copied().unwrap_or(0)))
            .collect();
        let mut topic_info: [Option<TopicInfo>; 3] = Default::default();
        for (s, name) in names.iter().enumerate() {
            let Some(name) = name else { continue };
            match topics.iter().find(|(t, _)| t.name == *name) {
                Some((t, _)) => topic_info[s] = Some(t.clone()),
                None => {
                    let what = ["depth", "colour", "thermal"][s];
                    let flag = ["--depth-topic", "--rgb-topic", "--thermal-topic"][s];
                    return Err(BagError::Topic {
                        path: path.to_path_buf(),
                        message: format!(
                            "no {what} topic {name}{} (choose one with {flag}); the bag has: {}",
                            if damage.is_some() {
                                " before the damage"
                            } else {
                                ""
                            },
                            list_topics(&topics)
                        ),
                    });
                }
            }
        }
        for s in &mut streams {
            s.sort_by(|a, b| a.stamp.total_cmp(&b.stamp));
        }
        let stamps = |s: &[Entry]| s.iter().map(|e| e.stamp).collect::<Vec<_>>();
        let depth_stamps = stamps(&streams[DEPTH]);
        let mut rgb_of = vec![None; streams[DEPTH].len()];
        for (d, c) in associate_unique(&depth_stamps, &stamps(&streams[RGB]), options.max_time_diff)
        {
            rgb_of[d] = Some(c);
        }
        let mut thermal_of = vec![None; streams[DEPTH].len()];
        let with_thermal = names[THERMAL].is_some();
        if with_thermal {
            for (d, t) in associate_unique(
                &depth_stamps,
                &stamps(&streams[THERMAL]),
                options.max_time_diff,
            ) {
                thermal_of[d] = Some(t);
            }
        }
        let mut plan = Vec::new();
        let mut wanted = HashMap::new();
        let pick = |e: &Entry| (e.message, e.ordinal);
        for (d, entry) in streams[DEPTH].iter().enumerate() {
            let Some(c) = rgb_of[d] else { continue };
            let thermal = match (with_thermal, thermal_of[d]) {
                (false, _) => None,
                (true, Some(t)) => Some(pick(&streams[THERMAL][t])),
                (true, None) => continue,
            };
            let frame = plan.len();
            let rgb = pick(&streams[RGB][c]);
            wanted.insert(entry.message, frame);
            wanted.insert(rgb.0, frame);
            if let Some(t) = thermal {
                wanted.insert(t.0, frame);
            }
            plan.push(PlannedFrame {
                timestamp: entry.stamp,
                name: stamp_name(entry.stamp),
                depth: pick(entry),
                rgb,
                thermal,
            });
        }
        let stream_counts = |s: usize, paired: usize| StreamCounts {
            topic: names[s].unwrap_or_default().to_string(),
            messages: streams[s].len(),
            paired,
            unpaired: streams[s].len() - paired,
        };
        let report = PairingReport {
            bag: path.display().to_string(),
            kind,
            messages: total_messages,
            frames: plan.len(),
            depth: stream_counts(DEPTH, plan.len()),
            rgb: stream_counts(RGB, plan.len()),
            thermal: with_thermal.then(|| stream_counts(THERMAL, plan.len())),
            max_time_diff: options.max_time_diff,
            damage,
        };
        if plan.is_empty() {
            return Err(BagError::Topic {
                path: path.to_path_buf(),
                message: format!(
                    "no frame: of {} depth messages on {} none has a colour{} partner within {} s \
                     (colour: {} messages on {}{})",
                    streams[DEPTH].len(),
                    options.topics.depth,
                    if with_thermal { " and thermal" } else { "" },
                    options.max_time_diff,
                    streams[RGB].len(),
                    options.topics.rgb,
                    report
                        .damage
                        .as_ref()
                        .map(|d| format!("; {d}"))
                        .unwrap_or_default()
                ),
            });
        }
        Ok(BagFrames {
            path: path.to_path_buf(),
            options: options.clone(),
            plan,
            wanted,
            pending: HashMap::new(),
            reader: None,
            next: 0,
            report,
            total_messages,
            topic_info,
        })
    }

    /// Frames the bag gives.
    pub fn len(&self) -> usize {
        self.plan.len()
    }

    /// True when there are none (never for an opened bag).
    pub fn is_empty(&self) -> bool {
        self.plan.is_empty()
    }

    /// The frames' plan: stamps and names.
    pub fn plan(&self) -> &[PlannedFrame] {
        &self.plan
    }

    /// Counts of the pairing and the damage, if any.
    pub fn report(&self) -> &PairingReport {
        &self.report
    }

    /// All messages of the bag (before any damage).
    pub fn total_messages(&self) -> usize {
        self.total_messages
    }

    /// Messages read so far by the second pass.
    pub fn messages_read(&self) -> usize {
        self.reader.as_ref().map_or(0, |r| r.messages_read())
    }

    fn message_error(&self, stream: usize, ordinal: usize, message: String) -> BagError {
        BagError::Message {
            path: self.path.clone(),
            topic: self.topic_info[stream]
                .as_ref()
                .map(|t| t.name.clone())
                .unwrap_or_default(),
            index: ordinal,
            message,
        }
    }

    /// Read on until the messages of frame `index` are all at hand.
    fn fetch(&mut self, index: usize) -> Result<()> {
        let f = &self.plan[index];
        let needed: Vec<usize> = [Some(f.depth.0), Some(f.rgb.0), f.thermal.map(|t| t.0)]
            .into_iter()
            .flatten()
            .collect();
        if self.reader.is_none() {
            self.reader = Some(BagReader::open(&self.path)?);
        }
        while needed.iter().any(|m| !self.pending.contains_key(m)) {
            let reader = self
                .reader
                .as_mut()
                .ok_or_else(|| BagError::format(&self.path, "internal: no reader"))?;
            let Some(m) = reader.next_message()? else {
                return Err(BagError::format(
                    &self.path,
                    format!("ended before the messages of frame {index} (was the bag changed while reading?)"),
                ));
            };
            if let Some(&frame) = self.wanted.get(&m.index) {
                if frame >= index {
                    self.pending.insert(m.index, m);
                }
            }
        }
        Ok(())
    }

    /// Skip to frame `index` and decode it. Frames are read in order: an index below the
    /// next one is an error; frames in between are read past without decoding.
    pub fn frame(&mut self, index: usize) -> Result<RawFrame> {
        if index >= self.plan.len() {
            return Err(BagError::format(
                &self.path,
                format!(
                    "frame {index} out of range (the bag has {})",
                    self.plan.len()
                ),
            ));
        }
        if index < self.next {
            return Err(BagError::format(
                &self.path,
                format!(
                    "frame {index} asked for after frame {}: a bag is read in order",
                    self.next - 1
                ),
            ));
        }
        self.fetch(index)?;
        let wanted = &self.wanted;
        self.pending
            .retain(|m, _| wanted.get(m).is_some_and(|f| *f >= index));
        let f = self.plan[index].clone();
        let depth_msg = self.take_message(f.depth.0, DEPTH, f.depth.1)?;
        let rgb_msg = self.take_message(f.rgb.0, RGB, f.rgb.1)?;
        let thermal_msg = match f.thermal {
            Some((m, o)) => Some((self.take_message(m, THERMAL, o)?, o)),
            None => None,
        };
        self.next = index + 1;
        let info = |s: usize| {
            self.topic_info[s]
                .clone()
                .ok_or_else(|| BagError::format(&self.path, "internal: topic not indexed"))
        };
        let (d_info, c_info) = (info(DEPTH)?, info(RGB)?);
        let depth = decode::depth(&depth_msg.data, &d_info, self.options.depth_factor)
            .map_err(|e| self.message_error(DEPTH, f.depth.1, e))?;
        let rgb =
            decode::rgb(&rgb_msg.data, &c_info).map_err(|e| self.message_error(RGB, f.rgb.1, e))?;
        let thermal = match thermal_msg {
            Some((m, o)) => {
                let t_info = info(THERMAL)?;
                Some(
                    decode::thermal(
                        &m.data,
                        &t_info,
                        self.options.thermal_scale.as_ref(),
                        self.options.thermal_counts,
                    )
                    .map_err(|e| self.message_error(THERMAL, o, e))?,
                )
            }
            None => None,
        };
        if let Some(ImageSizes {
            rgb: c,
            depth: d,
            thermal: t,
        }) = self.options.sizes
        {
            self.check_size(DEPTH, f.depth.1, depth.size(), d)?;
            self.check_size(RGB, f.rgb.1, rgb.size(), c)?;
            if let (Some(img), Some(want), Some((_, o))) = (&thermal, t, f.thermal) {
                self.check_size(THERMAL, o, img.size(), want)?;
            }
        }
        Ok(RawFrame {
            index,
            timestamp: f.timestamp,
            rgb,
            depth,
            thermal,
        })
    }

    fn take_message(
        &mut self,
        message: usize,
        stream: usize,
        ordinal: usize,
    ) -> Result<RawMessage> {
        self.pending
            .remove(&message)
            .ok_or_else(|| self.message_error(stream, ordinal, "internal: message not read".into()))
    }

    fn check_size(
        &self,
        stream: usize,
        ordinal: usize,
        got: (usize, usize),
        want: (usize, usize),
    ) -> Result<()> {
        if got != want {
            return Err(self.message_error(
                stream,
                ordinal,
                format!(
                    "image is {}x{}, the calibration says {}x{}",
                    got.0, got.1, want.0, want.1
                ),
            ));
        }
        Ok(())
    }
}

/// A frame's name from its stamp: the stamp with six decimals, as sequence files are named.
pub fn stamp_name(stamp: f64) -> String {
    format!("{stamp:.6}")
}
