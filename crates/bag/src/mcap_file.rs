//! MCAP files through the `mcap` crate's streaming reader, which holds one record or chunk at
//! a time. Messages may be CDR (ROS 2) or ROS 1 serialised; the channel's schema names the type.

use crate::error::{BagError, Result};
use crate::reader::{
    normalise_type, ContainerReader, Damage, FileMessage, Serialization, TopicInfo,
};
use mcap::sans_io::LinearReaderOptions;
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
    /// Set once the `mcap` reader has panicked: its state is then unknown.
    broken: bool,
}

impl McapReader {
    /// Open an MCAP file.
    pub fn open(path: &Path, prefix: Option<usize>) -> Result<McapReader> {
        let file = std::fs::File::open(path).map_err(|e| BagError::io(path, e))?;
        let len = file.metadata().map_err(|e| BagError::io(path, e))?.len();
        let count = Arc::new(AtomicU64::new(0));
        let source = Counting {
            inner: BufReader::with_capacity(1 << 16, file),
            count: count.clone(),
        };
        Ok(McapReader {
            messages: mcap::io::MessageReader::new_with_options(
                source,
                LinearReaderOptions::default().with_record_length_limit(record_length_limit(len)),
            ),
            count,
            prefix,
            broken: false,
        })
    }
}

impl ContainerReader for McapReader {
    fn next_message(&mut self) -> std::result::Result<Option<FileMessage>, Damage> {
        let position = || format!("near byte {}", self.count.load(Ordering::Relaxed));
        if self.broken {
            return Err(Damage {
                position: position(),
                message: "the file is damaged: a record could not be parsed".into(),
            });
        }
        // The `mcap` crate (0.26) panics on some damaged files where checked arithmetic is on
        // (a record longer than the uncompressed chunk holding it underflows a counter); a
        // damaged file is an error, so the panic is caught and reported as damage. The reader
        // owns its state and is not used again after a panic.
        let next = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.messages.next()));
        let Ok(next) = next else {
            self.broken = true;
            return Err(Damage {
                position: position(),
                message: "the file is damaged: a record could not be parsed".into(),
            });
        };
        match next {
            None => Ok(None),
            Some(Err(e)) => Err(Damage {
                position: position(),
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

/// The longest record an MCAP file of `len` bytes is read with. The reader buffers a record
/// whole, zero-filled to its announced length, so a damaged length must not be believed. A
/// record outside a chunk is never longer than the file; one inside a compressed chunk may
/// be, so the bound is 64 times the file (at least 64 MB), far beyond what images compress by.
fn record_length_limit(len: u64) -> usize {
    let limit = len.saturating_mul(64).max(64 << 20);
    usize::try_from(limit).unwrap_or(usize::MAX)
}
