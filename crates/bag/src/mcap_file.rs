//! MCAP files through the `mcap` crate's streaming reader, which holds one record or chunk at
//! a time. Messages may be CDR (ROS 2) or ROS 1 serialised; the channel's schema names the type.

use crate::error::{BagError, Result};
use crate::reader::{
    normalise_type, ContainerReader, Damage, FileMessage, Serialization, TopicInfo,
};
use std::io::{BufReader, Read};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// A `Read` that counts the bytes it has handed out, so damage can be located.
struct Counting<R> {
    inner: R,
    count: Arc<AtomicU64>,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.count.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
}

/// An MCAP file read message by message.
pub(crate) struct McapReader {
    messages: mcap::io::MessageReader<Counting<BufReader<std::fs::File>>>,
    count: Arc<AtomicU64>,
    prefix: Option<usize>,
}

impl McapReader {
    /// Open an MCAP file.
    pub fn open(path: &Path, prefix: Option<usize>) -> Result<McapReader> {
        let file = std::fs::File::open(path).map_err(|e| BagError::io(path, e))?;
        let count = Arc::new(AtomicU64::new(0));
        let source = Counting {
            inner: BufReader::with_capacity(1 << 16, file),
            count: count.clone(),
        };
        Ok(McapReader {
            messages: mcap::io::MessageReader::new(source),
            count,
            prefix,
        })
    }
}

impl ContainerReader for McapReader {
    fn next_message(&mut self) -> std::result::Result<Option<FileMessage>, Damage> {
        match self.messages.next() {
            None => Ok(None),
            Some(Err(e)) => Err(Damage {
                position: format!("near byte {}", self.count.load(Ordering::Relaxed)),
                message: match e {
                    mcap::McapError::UnexpectedEof => {
                        "the file ends in the middle of a record: it is truncated".to_string()
                    }
                    other => other.to_string(),
                },
            }),
            Some(Ok(m)) => {
                let msg_type = m
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| normalise_type(&s.name))
                    .unwrap_or_default();
                let serialization = match m.channel.message_encoding.as_str() {
                    "ros1" => Serialization::Ros1,
                    _ => Serialization::Cdr,
                };
                let mut data = m.data.into_owned();
                if let Some(n) = self.prefix {
                    data.truncate(n);
                }
                Ok(Some(FileMessage {
                    topic: TopicInfo {
                        name: m.channel.topic.clone(),
                        msg_type,
                        serialization,
                    },
                    log_time_ns: m.log_time,
                    data,
                }))
            }
        }
    }
}
