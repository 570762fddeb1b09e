//! A streaming reader of ROS 1 bags (format 2.0).
//!
//! The file is a sequence of records `header_len: u32, header, data_len: u32, data`; a header
//! is a list of `len: u32, name=value` fields, `op` giving the record type. Messages live in
//! chunk records (uncompressed, bz2 or lz4) next to the connection records that name their
//! topics; the index section after the chunks repeats what the chunks say and is skipped.
//!
//! The records are read one after the other from a buffered file, so only the current chunk
//! is in memory. The `rosbag` crate maps the whole file instead (its resident size grows with
//! the bag) and indexes into it by the header's `index_pos`, which a truncated bag does not
//! have; neither fits a reader that must stream and must survive truncation.

use crate::error::{BagError, Result};
use crate::reader::{ContainerReader, Damage, FileMessage, Serialization, TopicInfo};
use std::collections::HashMap;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

const MAGIC: &[u8] = b"#ROSBAG V2.0\n";
const OP_MESSAGE: u8 = 0x02;
const OP_BAG_HEADER: u8 = 0x03;
const OP_CHUNK: u8 = 0x05;
const OP_CONNECTION: u8 = 0x07;

/// Header fields of one record.
struct Fields(Vec<(String, Vec<u8>)>);

impl Fields {
    fn parse(bytes: &[u8]) -> std::result::Result<Fields, String> {
        let mut out = Vec::new();
        let mut rest = bytes;
        while !rest.is_empty() {
            let len = read_u32(rest).ok_or("header field length cut off")? as usize;
            rest = &rest[4..];
            if len > rest.len() {
                return Err(format!("header field of {len} bytes overruns its header"));
            }
            let field = &rest[..len];
            rest = &rest[len..];
            let eq = field
                .iter()
                .position(|b| *b == b'=')
                .ok_or("header field without `=`")?;
            let name = String::from_utf8_lossy(&field[..eq]).into_owned();
            out.push((name, field[eq + 1..].to_vec()));
        }
        Ok(Fields(out))
    }

    fn get(&self, name: &str) -> Option<&[u8]> {
        self.0
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    fn op(&self) -> std::result::Result<u8, String> {
        match self.get("op") {
            Some([op]) => Ok(*op),
            _ => Err("record without a one-byte `op` field".into()),
        }
    }

    fn u32(&self, name: &str) -> std::result::Result<u32, String> {
        self.get(name)
            .and_then(read_u32)
            .ok_or_else(|| format!("record without a 4-byte `{name}` field"))
    }

    fn u64(&self, name: &str) -> std::result::Result<u64, String> {
        self.get(name)
            .filter(|v| v.len() == 8)
            .map(|v| {
                let mut b = [0u8; 8];
                b.copy_from_slice(v);
                u64::from_le_bytes(b)
            })
            .ok_or_else(|| format!("record without an 8-byte `{name}` field"))
    }

    fn text(&self, name: &str) -> std::result::Result<String, String> {
        self.get(name)
            .map(|v| String::from_utf8_lossy(v).into_owned())
            .ok_or_else(|| format!("record without a `{name}` field"))
    }
}

fn read_u32(b: &[u8]) -> Option<u32> {
    b.get(..4)
        .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}

/// The connection table of one bag file: connection id -> topic.
#[derive(Default)]
struct Connections(HashMap<u32, TopicInfo>);

impl Connections {
    fn add(&mut self, header: &Fields, data: &[u8]) -> std::result::Result<(), String> {
        let conn = header.u32("conn")?;
        let topic = header.text("topic")?;
        let fields = Fields::parse(data)?;
        let msg_type = fields.text("type")?;
        self.0.insert(
            conn,
            TopicInfo {
                name: topic,
                msg_type,
                serialization: Serialization::Ros1,
            },
        );
        Ok(())
    }
}

/// A ROS 1 bag read record by record.
pub(crate) struct Ros1Reader {
    path: PathBuf,
    file: BufReader<std::fs::File>,
    len: u64,
    pos: u64,
    index_pos: u64,
    connections: Connections,
    /// The current chunk's decompressed records and the read position in them.
    chunk: Vec<u8>,
    chunk_pos: usize,
    chunk_offset: u64,
    prefix: Option<usize>,
}

impl Ros1Reader {
    /// Open a bag file and read its header.
    pub fn open(path: &Path, prefix: Option<usize>) -> Result<Ros1Reader> {
        let file = std::fs::File::open(path).map_err(|e| BagError::io(path, e))?;
        let len = file.metadata().map_err(|e| BagError::io(path, e))?.len();
        let mut reader = Ros1Reader {
            path: path.to_path_buf(),
            file: BufReader::with_capacity(1 << 16, file),
            len,
            pos: 0,
            index_pos: 0,
            connections: Connections::default(),
            chunk: Vec::new(),
            chunk_pos: 0,
            chunk_offset: 0,
            prefix,
        };
        let mut magic = [0u8; 13];
        reader
            .file
            .read_exact(&mut magic)
            .map_err(|_| BagError::format(path, "too short for a ROS 1 bag"))?;
        if magic != MAGIC {
            let shown = String::from_utf8_lossy(&magic).trim().to_string();
            return Err(BagError::format(
                path,
                format!("`{shown}`: only ROS 1 bag format 2.0 (#ROSBAG V2.0) is supported"),
            ));
        }
        reader.pos = MAGIC.len() as u64;
        let (header, _) = reader
            .read_record()
            .map_err(|d| BagError::format(path, format!("bag header: {}", d.message)))?;
        let op = header.op().map_err(|m| BagError::format(path, m))?;
        if op != OP_BAG_HEADER {
            return Err(BagError::format(
                path,
                format!("the first record is op {op:#04x}, not the bag header"),
            ));
        }
        reader.index_pos = header
            .u64("index_pos")
            .map_err(|m| BagError::format(path, format!("bag header: {m}")))?;
        Ok(reader)
    }

    fn damage(&self, at: u64, message: impl Into<String>) -> Damage {
        Damage {
            position: format!("at byte {at}"),
            message: message.into(),
        }
    }

    /// Read `n` bytes, refusing lengths beyond the end of the file (garbage lengths would
    /// otherwise ask for gigabytes).
    fn read_exact_len(
        &mut self,
        n: u64,
        at: u64,
        what: &str,
    ) -> std::result::Result<Vec<u8>, Damage> {
        if self.pos + n > self.len {
            return Err(self.damage(
                at,
                format!(
                    "{what} of {n} bytes runs past the end of the file ({} bytes): the bag is \
                     truncated",
                    self.len
                ),
            ));
        }
        let mut buf = vec![0u8; n as usize];
        self.file
            .read_exact(&mut buf)
            .map_err(|e| self.damage(at, format!("{what}: {e}")))?;
        self.pos += n;
        Ok(buf)
    }

    fn read_len(&mut self, at: u64, what: &str) -> std::result::Result<u64, Damage> {
        let b = self.read_exact_len(4, at, what)?;
        Ok(u64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])))
    }

    /// One top-level record: its header fields and data.
    fn read_record(&mut self) -> std::result::Result<(Fields, Vec<u8>), Damage> {
        let at = self.pos;
        let header_len = self.read_len(at, "record header length")?;
        let header = self.read_exact_len(header_len, at, "record header")?;
        let fields = Fields::parse(&header).map_err(|m| self.damage(at, m))?;
        let data_len = self.read_len(at, "record data length")?;
        let data = self.read_exact_len(data_len, at, "record data")?;
        Ok((fields, data))
    }

    /// Skip a record's data without reading it.
    fn skip(&mut self, at: u64) -> std::result::Result<(), Damage> {
        let data_len = self.read_len(at, "record data length")?;
        if self.pos + data_len > self.len {
            return Err(self.damage(at, "record data runs past the end of the file"));
        }
        self.file
            .seek_relative(data_len as i64)
            .map_err(|e| self.damage(at, e.to_string()))?;
        self.pos += data_len;
        Ok(())
    }

    fn decompress(
        &self,
        header: &Fields,
        data: Vec<u8>,
        at: u64,
    ) -> std::result::Result<Vec<u8>, Damage> {
        let size = header.u32("size").map_err(|m| self.damage(at, m))? as usize;
        let compression = header.text("compression").map_err(|m| self.damage(at, m))?;
        // The announced size is only a hint for the buffer (a damaged one must not reserve
        // gigabytes), and decompression stops one byte past it: a damaged stream cannot
        // inflate beyond what the header promised.
        let limit = size as u64 + 1;
        let hint = size.min(data.len().saturating_mul(8)).min(1 << 26);
        let out = match compression.as_str() {
            "none" => data,
            "bz2" => {
                let mut out = Vec::with_capacity(hint);
                bzip2::read::BzDecoder::new(&data[..])
                    .take(limit)
                    .read_to_end(&mut out)
                    .map_err(|e| self.damage(at, format!("bz2 chunk: {e}")))?;
                out
            }
            "lz4" => {
                let mut out = Vec::with_capacity(hint);
                lz4::Decoder::new(&data[..])
                    .and_then(|d| d.take(limit).read_to_end(&mut out))
                    .map_err(|e| self.damage(at, format!("lz4 chunk: {e}")))?;
                out
            }
            other => {
                return Err(self.damage(at, format!("chunk compression `{other}` is not supported")))
            }
        };
        if out.len() != size {
            return Err(self.damage(
                at,
                format!("chunk holds {} bytes, its header says {size}", out.len()),
            ));
        }
        Ok(out)
    }

    /// The next record inside the current chunk.
    fn next_in_chunk(
        &mut self,
    ) -> std::result::Result<Option<(Fields, std::ops::Range<usize>)>, Damage> {
        if self.chunk_pos >= self.chunk.len() {
            return Ok(None);
        }
        let at = self.chunk_offset;
        let bad = |m: &str| Damage {
            position: format!("in the chunk at byte {at}"),
            message: m.to_string(),
        };
        let c = &self.chunk;
        let mut p = self.chunk_pos;
        let hl = read_u32(&c[p..]).ok_or_else(|| bad("record cut off"))? as usize;
        p += 4;
        let header = c
            .get(p..p + hl)
            .ok_or_else(|| bad("record header overruns the chunk"))?;
        let fields = Fields::parse(header).map_err(|m| bad(&m))?;
        p += hl;
        let dl =
            read_u32(c.get(p..).unwrap_or_default()).ok_or_else(|| bad("record cut off"))? as usize;
        p += 4;
        if p + dl > c.len() {
            return Err(bad("record data overruns the chunk"));
        }
        self.chunk_pos = p + dl;
        Ok(Some((fields, p..p + dl)))
    }

    fn message(
        &self,
        fields: &Fields,
        data: &[u8],
        at: u64,
    ) -> std::result::Result<FileMessage, Damage> {
        let conn = fields.u32("conn").map_err(|m| self.damage(at, m))?;
        let time = fields.u64("time").map_err(|m| self.damage(at, m))?;
        let topic = self.connections.0.get(&conn).cloned().ok_or_else(|| {
            self.damage(
                at,
                format!("message on connection {conn}, which no connection record defines"),
            )
        })?;
        // ROS 1 time: seconds then nanoseconds, each u32 little-endian.
        let log_time_ns = (time & 0xffff_ffff) * 1_000_000_000 + (time >> 32);
        let keep = self.prefix.map_or(data.len(), |n| n.min(data.len()));
        Ok(FileMessage {
            topic,
            log_time_ns,
            data: data[..keep].to_vec(),
        })
    }
}

impl ContainerReader for Ros1Reader {
    fn next_message(&mut self) -> std::result::Result<Option<FileMessage>, Damage> {
        loop {
            while let Some((fields, range)) = self.next_in_chunk()? {
                let at = self.chunk_offset;
                match fields.op().map_err(|m| self.damage(at, m))? {
                    OP_MESSAGE => {
                        let m = self.message(&fields, &self.chunk[range], at)?;
                        return Ok(Some(m));
                    }
                    OP_CONNECTION => {
                        let data = self.chunk[range].to_vec();
                        self.connections
                            .add(&fields, &data)
                            .map_err(|m| self.damage(at, m))?;
                    }
                    _ => {}
                }
            }
            if self.pos >= self.len {
                if self.index_pos > self.len {
                    return Err(self.damage(
                        self.pos,
                        format!(
                            "the file ends before its index (at byte {}): the bag is truncated",
                            self.index_pos
                        ),
                    ));
                }
                return Ok(None);
            }
            let at = self.pos;
            let header_len = self.read_len(at, "record header length")?;
            let header = self.read_exact_len(header_len, at, "record header")?;
            let fields = Fields::parse(&header).map_err(|m| self.damage(at, m))?;
            match fields.op().map_err(|m| self.damage(at, m))? {
                OP_CHUNK => {
                    let data_len = self.read_len(at, "chunk length")?;
                    let data = self.read_exact_len(data_len, at, "chunk")?;
                    self.chunk = self.decompress(&fields, data, at)?;
                    self.chunk_pos = 0;
                    self.chunk_offset = at;
                }
                OP_CONNECTION => {
                    let data_len = self.read_len(at, "record data length")?;
                    let data = self.read_exact_len(data_len, at, "connection record")?;
                    self.connections
                        .add(&fields, &data)
                        .map_err(|m| self.damage(at, m))?;
                }
                OP_MESSAGE => {
                    let data_len = self.read_len(at, "record data length")?;
                    let data = self.read_exact_len(data_len, at, "message")?;
                    return self.message(&fields, &data, at).map(Some);
                }
                _ => self.skip(at)?,
            }
        }
    }
}

impl std::fmt::Debug for Ros1Reader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ros1Reader")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}
