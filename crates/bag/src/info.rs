//! `bag info`: what a bag holds, per topic: type, messages, rate, encodings, image sizes.

use crate::decode::{self, CAMERA_INFO_TYPE, COMPRESSED_TYPE, IMAGE_TYPE};
use crate::error::{BagError, Result};
use crate::frames::INDEX_PREFIX;
use crate::reader::{BagReader, TopicInfo};
use std::collections::{BTreeSet, HashMap};
use std::path::Path;

/// One topic's summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TopicStats {
    /// The topic.
    pub name: String,
    /// Its type (ROS 1 spelling).
    pub msg_type: String,
    /// `ros1` or `cdr`.
    pub serialization: String,
    /// Messages.
    pub count: usize,
    /// First and last header stamp (or receive time for messages without a header), seconds.
    pub first_stamp: Option<f64>,
    /// Last stamp, seconds.
    pub last_stamp: Option<f64>,
    /// Messages per second over the stamps.
    pub rate_hz: Option<f64>,
    /// Encodings (images) or formats (compressed images) seen.
    pub encodings: Vec<String>,
    /// Image sizes seen, `WxH` (CameraInfo: the calibrated size).
    pub sizes: Vec<String>,
}

/// A bag's summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BagInfo {
    /// The bag.
    pub path: String,
    /// Container kind.
    pub kind: String,
    /// Messages in all.
    pub messages: usize,
    /// Per topic, in order of first appearance.
    pub topics: Vec<TopicStats>,
    /// Damage, if the bag breaks before its end.
    pub damage: Option<String>,
}

#[derive(Default)]
struct Acc {
    count: usize,
    first: Option<f64>,
    last: Option<f64>,
    encodings: BTreeSet<String>,
    sizes: BTreeSet<(u32, u32)>,
}

fn has_header(t: &TopicInfo) -> bool {
    matches!(
        t.msg_type.as_str(),
        IMAGE_TYPE | COMPRESSED_TYPE | CAMERA_INFO_TYPE
    )
}

/// Read the whole bag (headers only) and summarise it; `progress` gets the messages read.
pub fn bag_info(path: &Path, progress: &mut dyn FnMut(usize)) -> Result<BagInfo> {
    let mut reader = BagReader::open_headers(path, INDEX_PREFIX)?;
    let mut acc: HashMap<usize, Acc> = HashMap::new();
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
        let topic = &reader.topics()[m.topic];
        let a = acc.entry(m.topic).or_default();
        let ordinal = a.count;
        a.count += 1;
        let bad = |e: String| BagError::Message {
            path: path.to_path_buf(),
            topic: topic.name.clone(),
            index: ordinal,
            message: e,
        };
        let stamp = if has_header(topic) {
            crate::msg::decode_header(&m.data, topic.serialization)
                .map_err(bad)?
                .seconds()
        } else {
            m.log_time_ns as f64 * 1e-9
        };
        a.first = Some(a.first.map_or(stamp, |f: f64| f.min(stamp)));
        a.last = Some(a.last.map_or(stamp, |l: f64| l.max(stamp)));
        match topic.msg_type.as_str() {
            IMAGE_TYPE | COMPRESSED_TYPE => {
                let (size, encoding) = decode::size_and_encoding(&m.data, topic).map_err(bad)?;
                a.encodings.insert(encoding);
                if let Some(s) = size {
                    a.sizes.insert(s);
                }
            }
            CAMERA_INFO_TYPE => {
                if let Ok(ci) = crate::msg::decode_camera_info(&m.data, topic.serialization) {
                    a.encodings.insert(ci.distortion_model);
                    a.sizes.insert((ci.width, ci.height));
                }
            }
            _ => {}
        }
        if m.index % 64 == 0 {
            progress(m.index + 1);
        }
    }
    progress(reader.messages_read());
    let topics = reader
        .topics()
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let a = acc.remove(&i).unwrap_or_default();
            let rate = match (a.first, a.last) {
                (Some(f), Some(l)) if a.count > 1 && l > f => Some((a.count - 1) as f64 / (l - f)),
                _ => None,
            };
            TopicStats {
                name: t.name.clone(),
                msg_type: t.msg_type.clone(),
                serialization: match t.serialization {
                    crate::reader::Serialization::Ros1 => "ros1".into(),
                    crate::reader::Serialization::Cdr => "cdr".into(),
                },
                count: a.count,
                first_stamp: a.first,
                last_stamp: a.last,
                rate_hz: rate,
                encodings: a.encodings.into_iter().collect(),
                sizes: a
                    .sizes
                    .into_iter()
                    .map(|(w, h)| format!("{w}x{h}"))
                    .collect(),
            }
        })
        .collect();
    Ok(BagInfo {
        path: path.display().to_string(),
        kind: reader.kind().as_str().to_string(),
        messages: reader.messages_read(),
        topics,
        damage,
    })
}

impl BagInfo {
    /// A table for people.
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} ({}), {} messages",
            self.path, self.kind, self.messages
        );
        for t in &self.topics {
            let _ = writeln!(
                s,
                "  {}\n    {} [{}], {} messages{}{}{}",
                t.name,
                t.msg_type,
                t.serialization,
                t.count,
                t.rate_hz
                    .map(|r| format!(", {r:.2} Hz"))
                    .unwrap_or_default(),
                if t.encodings.is_empty() {
                    String::new()
                } else {
                    format!(", {}", t.encodings.join(" | "))
                },
                if t.sizes.is_empty() {
                    String::new()
                } else {
                    format!(", {}", t.sizes.join(" | "))
                },
            );
        }
        if let Some(d) = &self.damage {
            let _ = writeln!(s, "  damaged: {d}");
        }
        s
    }
}
