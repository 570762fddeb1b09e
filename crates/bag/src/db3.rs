//! ROS 2 sqlite3 storage (`.db3`): tables `topics(id, name, type, serialization_format)` and
//! `messages(id, topic_id, timestamp, data)`. Rows are fetched one at a time by increasing
//! `id` (the order the recorder wrote them; `id` is the rowid, so each fetch is an index
//! lookup), so only one message is in memory.

use crate::error::{BagError, Result};
use crate::reader::{
    normalise_type, ContainerReader, Damage, FileMessage, Serialization, TopicInfo,
};
use rusqlite::{Connection, OpenFlags, OptionalExtension};
use std::collections::HashMap;
use std::path::Path;

/// A `.db3` file read row by row.
pub(crate) struct SqliteReader {
    db: Connection,
    topics: HashMap<i64, TopicInfo>,
    last_id: i64,
    prefix: Option<usize>,
}

impl SqliteReader {
    /// Open a `.db3` file read-only and read its topic table.
    pub fn open(path: &Path, prefix: Option<usize>) -> Result<SqliteReader> {
        let bad = |e: rusqlite::Error| BagError::format(path, format!("sqlite3: {e}"));
        let db = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(bad)?;
        let mut topics = HashMap::new();
        {
            let mut stmt = db
                .prepare("SELECT id, name, type, serialization_format FROM topics")
                .map_err(|e| {
                    BagError::format(path, format!("not a ROS 2 bag (no topics table): {e}"))
                })?;
            let rows = stmt
                .query_map([], |r| {
                    Ok((
                        r.get::<_, i64>(0)?,
                        r.get::<_, String>(1)?,
                        r.get::<_, String>(2)?,
                        r.get::<_, String>(3)?,
                    ))
                })
                .map_err(bad)?;
            for row in rows {
                let (id, name, ty, format) = row.map_err(bad)?;
                let serialization = if format == "ros1" {
                    Serialization::Ros1
                } else {
                    Serialization::Cdr
                };
                topics.insert(
                    id,
                    TopicInfo {
                        name,
                        msg_type: normalise_type(&ty),
                        serialization,
                    },
                );
            }
        }
        Ok(SqliteReader {
            db,
            topics,
            last_id: i64::MIN,
            prefix,
        })
    }
}

impl ContainerReader for SqliteReader {
    fn next_message(&mut self) -> std::result::Result<Option<FileMessage>, Damage> {
        let sql = match self.prefix {
            Some(n) => format!(
                "SELECT id, topic_id, timestamp, substr(data, 1, {n}) FROM messages \
                 WHERE id > ?1 ORDER BY id LIMIT 1"
            ),
            None => "SELECT id, topic_id, timestamp, data FROM messages WHERE id > ?1 \
                     ORDER BY id LIMIT 1"
                .to_string(),
        };
        let after = self.last_id;
        let damage = |e: rusqlite::Error| Damage {
            position: format!("after row {after}"),
            message: format!("sqlite3: {e}"),
        };
        let mut stmt = self.db.prepare_cached(&sql).map_err(damage)?;
        let row = stmt
            .query_row([after], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, i64>(1)?,
                    r.get::<_, i64>(2)?,
                    r.get::<_, Vec<u8>>(3)?,
                ))
            })
            .optional()
            .map_err(damage)?;
        let Some((id, topic_id, timestamp, data)) = row else {
            return Ok(None);
        };
        self.last_id = id;
        let topic = self.topics.get(&topic_id).cloned().ok_or_else(|| Damage {
            position: format!("at row {id}"),
            message: format!("message of topic id {topic_id}, which the topics table lacks"),
        })?;
        Ok(Some(FileMessage {
            topic,
            log_time_ns: timestamp.max(0) as u64,
            data,
        }))
    }
}
