//! Messages of a bag in file order, one at a time, whatever the container: a ROS 1 `.bag`, a
//! ROS 2 `.mcap`, a ROS 2 `.db3` (sqlite3), or a ROS 2 bag folder (`metadata.yaml` naming its
//! `.db3` or `.mcap` files, read one after the other).
//!
//! Only the current record (a ROS 1 chunk, an MCAP chunk, one sqlite row) is held in memory,
//! so memory does not depend on the bag's length. A bag that breaks in the middle (a recording
//! cut short, a copy that did not finish) yields every whole message before the damage and
//! then [`BagError::Damaged`].

use crate::error::{BagError, Result};
use crate::{db3, mcap_file, ros1};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// How a topic's messages are serialised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Serialization {
    /// ROS 1: little-endian, packed, `uint32` lengths.
    Ros1,
    /// ROS 2: OMG CDR with a 4-byte encapsulation header.
    Cdr,
}

/// A topic of the bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// The topic name, e.g. `/kinect2/sd/image_depth_rect`.
    pub name: String,
    /// The message type in ROS 1 spelling (`sensor_msgs/Image`; ROS 2's `sensor_msgs/msg/Image`
    /// is normalised to it).
    pub msg_type: String,
    /// How its messages are serialised.
    pub serialization: Serialization,
}

/// The kind of container.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BagKind {
    /// ROS 1 bag, format 2.0.
    Ros1,
    /// MCAP (ROS 2's default since Iron).
    Mcap,
    /// ROS 2 sqlite3 storage (`.db3`).
    Sqlite,
}

impl BagKind {
    /// A short name for messages and reports.
    pub fn as_str(&self) -> &'static str {
        match self {
            BagKind::Ros1 => "ROS 1 bag",
            BagKind::Mcap => "MCAP",
            BagKind::Sqlite => "ROS 2 sqlite3",
        }
    }
}

/// One message as stored.
#[derive(Debug, Clone)]
pub struct RawMessage {
    /// Position among all messages of the bag, 0-based, in file order.
    pub index: usize,
    /// Index into [`BagReader::topics`].
    pub topic: usize,
    /// When the recorder received it, nanoseconds (not the header stamp).
    pub log_time_ns: u64,
    /// The serialised message (in header-only mode at most the first bytes).
    pub data: Vec<u8>,
}

/// A message as a container reader hands it over, before topics are numbered bag-wide.
pub(crate) struct FileMessage {
    pub topic: TopicInfo,
    pub log_time_ns: u64,
    pub data: Vec<u8>,
}

/// Where a container reader stopped on damage.
pub(crate) struct Damage {
    pub position: String,
    pub message: String,
}

/// A reader of one container file.
pub(crate) trait ContainerReader: Send {
    /// The next message, `Ok(None)` at a clean end.
    fn next_message(&mut self) -> std::result::Result<Option<FileMessage>, Damage>;
}

/// Normalise a ROS 2 type name (`pkg/msg/Name`) to ROS 1's (`pkg/Name`).
pub fn normalise_type(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts[..] {
        [pkg, "msg", ty] => format!("{pkg}/{ty}"),
        _ => name.to_string(),
    }
}

/// Does `path` look like a bag (rather than a sequence folder)?
pub fn is_bag(path: &Path) -> bool {
    if path.is_dir() {
        return path.join("metadata.yaml").is_file();
    }
    detect_file(path).is_some()
}

/// The container kind of a single file, from its first bytes.
fn detect_file(path: &Path) -> Option<BagKind> {
    use std::io::Read;
    let mut magic = [0u8; 16];
    let mut file = std::fs::File::open(path).ok()?;
    let mut n = 0;
    while n < magic.len() {
        match file.read(&mut magic[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(_) => return None,
        }
    }
    let magic = &magic[..n];
    if magic.starts_with(b"#ROSBAG") {
        Some(BagKind::Ros1)
    } else if magic.starts_with(b"\x89MCAP") {
        Some(BagKind::Mcap)
    } else if magic.starts_with(b"SQLite format 3\0") {
        Some(BagKind::Sqlite)
    } else {
        None
    }
}

/// The files of a ROS 2 bag folder, from its `metadata.yaml`.
fn folder_files(dir: &Path) -> Result<Vec<PathBuf>> {
    use yaml_rust2::YamlLoader;
    let meta = dir.join("metadata.yaml");
    let text = std::fs::read_to_string(&meta).map_err(|e| BagError::io(&meta, e))?;
    let docs = YamlLoader::load_from_str(&text)
        .map_err(|e| BagError::format(&meta, format!("not YAML: {e}")))?;
    let info = docs
        .first()
        .map(|d| &d["rosbag2_bagfile_information"])
        .filter(|i| !i.is_badvalue())
        .ok_or_else(|| {
            BagError::format(
                &meta,
                "no `rosbag2_bagfile_information`: not a ROS 2 bag's metadata",
            )
        })?;
    let compression = info["compression_format"].as_str().unwrap_or("");
    let mode = info["compression_mode"].as_str().unwrap_or("");
    if !compression.is_empty() && !mode.is_empty() && mode != "NONE" {
        return Err(BagError::format(
            &meta,
            format!(
                "the bag is compressed ({compression}, mode {mode}); decompress it first with \
                 `ros2 bag decompress`"
            ),
        ));
    }
    let files: Vec<PathBuf> = info["relative_file_paths"]
        .as_vec()
        .map(|v| {
            v.iter()
                .filter_map(|p| p.as_str())
                .map(|p| dir.join(p))
                .collect()
        })
        .unwrap_or_default();
    if files.is_empty() {
        return Err(BagError::format(
            &meta,
            "`relative_file_paths` lists no storage file",
        ));
    }
    for f in &files {
        if !f.is_file() {
            return Err(BagError::format(
                &meta,
                format!("lists {}, which does not exist", f.display()),
            ));
        }
    }
    Ok(files)
}

/// The messages of a bag in file order.
pub struct BagReader {
    path: PathBuf,
    kind: BagKind,
    files: Vec<PathBuf>,
    next_file: usize,
    current: Option<(PathBuf, Box<dyn ContainerReader>)>,
    topics: Vec<TopicInfo>,
    topic_ids: HashMap<(String, String), usize>,
    read: usize,
    last_topic: Option<usize>,
    prefix: Option<usize>,
    finished: bool,
}

impl BagReader {
    /// Open a bag file or a ROS 2 bag folder.
    pub fn open(path: &Path) -> Result<BagReader> {
        Self::open_with(path, None)
    }

    /// Open a bag, keeping only the first `prefix` bytes of each message: enough for headers,
    /// image sizes and encodings, at a fraction of the copying.
    pub fn open_headers(path: &Path, prefix: usize) -> Result<BagReader> {
        Self::open_with(path, Some(prefix))
    }

    fn open_with(path: &Path, prefix: Option<usize>) -> Result<BagReader> {
        if !path.exists() {
            return Err(BagError::format(path, "no such file or folder"));
        }
        let files = if path.is_dir() {
            folder_files(path)?
        } else {
            vec![path.to_path_buf()]
        };
        let kinds: Vec<Option<BagKind>> = files.iter().map(|f| detect_file(f)).collect();
        let kind = match kinds.first().copied().flatten() {
            Some(k) => k,
            None => {
                return Err(BagError::format(
                    &files[0],
                    "not a bag: neither a ROS 1 bag (#ROSBAG V2.0), an MCAP file nor a ROS 2 \
                     sqlite3 file",
                ))
            }
        };
        if let Some(i) = kinds.iter().position(|k| *k != Some(kind)) {
            return Err(BagError::format(
                &files[i],
                format!(
                    "is not a {} file like {}",
                    kind.as_str(),
                    files[0].display()
                ),
            ));
        }
        let mut reader = BagReader {
            path: path.to_path_buf(),
            kind,
            files,
            next_file: 0,
            current: None,
            topics: Vec::new(),
            topic_ids: HashMap::new(),
            read: 0,
            last_topic: None,
            prefix,
            finished: false,
        };
        reader.open_next_file()?;
        Ok(reader)
    }

    fn open_next_file(&mut self) -> Result<bool> {
        let Some(file) = self.files.get(self.next_file).cloned() else {
            self.current = None;
            return Ok(false);
        };
        self.next_file += 1;
        let reader: Box<dyn ContainerReader> = match self.kind {
            BagKind::Ros1 => Box::new(ros1::Ros1Reader::open(&file, self.prefix)?),
            BagKind::Mcap => Box::new(mcap_file::McapReader::open(&file, self.prefix)?),
            BagKind::Sqlite => Box::new(db3::SqliteReader::open(&file, self.prefix)?),
        };
        self.current = Some((file, reader));
        Ok(true)
    }

    /// The bag as named by the user.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The container kind.
    pub fn kind(&self) -> BagKind {
        self.kind
    }

    /// The topics seen so far (all of them once the reader has reached the end).
    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    /// Messages read so far.
    pub fn messages_read(&self) -> usize {
        self.read
    }

    /// The next message in file order; `Ok(None)` at the end. After an error the reader
    /// stays at its end.
    pub fn next_message(&mut self) -> Result<Option<RawMessage>> {
        if self.finished {
            return Ok(None);
        }
        loop {
            let Some((file, reader)) = self.current.as_mut() else {
                self.finished = true;
                return Ok(None);
            };
            match reader.next_message() {
                Ok(Some(m)) => {
                    let key = (m.topic.name.clone(), m.topic.msg_type.clone());
                    let topic = match self.topic_ids.get(&key) {
                        Some(&t) => t,
                        None => {
                            self.topics.push(m.topic);
                            self.topic_ids.insert(key, self.topics.len() - 1);
                            self.topics.len() - 1
                        }
                    };
                    let index = self.read;
                    self.read += 1;
                    self.last_topic = Some(topic);
                    return Ok(Some(RawMessage {
                        index,
                        topic,
                        log_time_ns: m.log_time_ns,
                        data: m.data,
                    }));
                }
                Ok(None) => {
                    if let Err(e) = self.open_next_file() {
                        self.finished = true;
                        return Err(e);
                    }
                }
                Err(damage) => {
                    let file = file.clone();
                    self.finished = true;
                    self.current = None;
                    return Err(BagError::Damaged {
                        path: file,
                        position: damage.position,
                        messages_read: self.read,
                        last_topic: self.last_topic.map(|t| self.topics[t].name.clone()),
                        message: damage.message,
                    });
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ros2_type_names_are_normalised() {
        assert_eq!(normalise_type("sensor_msgs/msg/Image"), "sensor_msgs/Image");
        assert_eq!(normalise_type("sensor_msgs/Image"), "sensor_msgs/Image");
    }

    #[test]
    fn non_bags_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("x.bag");
        std::fs::write(&f, b"hello world, not a bag").unwrap();
        assert!(!is_bag(&f));
        let e = BagReader::open(&f).err().unwrap().to_string();
        assert!(e.contains("x.bag") && e.contains("not a bag"), "{e}");
        let e = BagReader::open(dir.path()).err().unwrap().to_string();
        assert!(e.contains("metadata.yaml"), "{e}");
    }

    #[test]
    fn folder_metadata_lists_files() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("metadata.yaml"),
            "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  \
             relative_file_paths:\n    - missing_0.mcap\n",
        )
        .unwrap();
        assert!(is_bag(dir.path()));
        let e = BagReader::open(dir.path()).err().unwrap().to_string();
        assert!(
            e.contains("missing_0.mcap") && e.contains("does not exist"),
            "{e}"
        );
    }
}
