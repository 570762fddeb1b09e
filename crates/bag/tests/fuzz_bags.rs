//! Fuzz tests of the bag readers: small bags of each container (ROS 1 `.bag` uncompressed, bz2
//! and lz4; MCAP plain and compressed, with CDR and ROS 1 messages; ROS 2 `.db3`; a ROS 2 bag
//! folder's `metadata.yaml`) are written here byte by byte, then mutated and read through
//! every entry point a user's bag meets: indexing and pairing frames, reading every frame,
//! `bag info`, and the CameraInfo search of `bag calibration`. A reader must return (an error
//! is fine; a panic, a hang or an allocation far beyond the file is not).
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../../../tests/common/mutate.rs"]
mod mutate;

use mutate::{guarded, peak_rss, Mutator, RSS_BOUND};
use rdh_bag::calibration::first_camera_infos;
use rdh_bag::info::bag_info;
use rdh_bag::{BagFrames, BagReader, FrameOptions, Topics};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Cases per container (each case reads the bag four times over).
const CASES: usize = 300;

const DEPTH: &str = "/cam/depth";
const RGB: &str = "/cam/rgb";
const THERMAL: &str = "/cam/thermal";
const INFO: &str = "/cam/camera_info";
const IMAGE_TYPE: &str = "sensor_msgs/Image";
const INFO_TYPE: &str = "sensor_msgs/CameraInfo";
const W: u32 = 8;
const H: u32 = 6;

/// One message of the test bags.
struct Msg {
    topic: &'static str,
    sec: u32,
    nsec: u32,
    encoding: &'static str,
    bytes_per_pixel: u32,
}

/// Two frames of depth, colour and thermal, and one CameraInfo.
fn messages() -> Vec<Msg> {
    let mut out = Vec::new();
    for nsec in [0u32, 33_333_333] {
        for (topic, encoding, bpp) in [(DEPTH, "16UC1", 2), (RGB, "rgb8", 3), (THERMAL, "mono8", 1)]
        {
            out.push(Msg {
                topic,
                sec: 10,
                nsec,
                encoding,
                bytes_per_pixel: bpp,
            });
        }
    }
    out.push(Msg {
        topic: INFO,
        sec: 10,
        nsec: 0,
        encoding: "",
        bytes_per_pixel: 0,
    });
    out
}

fn pixels(m: &Msg) -> Vec<u8> {
    (0..W * H * m.bytes_per_pixel)
        .map(|i| (i * 7 + m.nsec % 251) as u8)
        .collect()
}

// ---- ROS 1 serialisation: packed little-endian, u32 lengths ----

fn ros1_string(out: &mut Vec<u8>, s: &str) {
    out.extend((s.len() as u32).to_le_bytes());
    out.extend(s.as_bytes());
}

fn ros1_message(m: &Msg) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend(1u32.to_le_bytes()); // seq
    b.extend(m.sec.to_le_bytes());
    b.extend(m.nsec.to_le_bytes());
    ros1_string(&mut b, "cam");
    b.extend(H.to_le_bytes());
    b.extend(W.to_le_bytes());
    if m.topic == INFO {
        ros1_string(&mut b, "plumb_bob");
        b.extend(5u32.to_le_bytes());
        for v in [0.1f64, -0.2, 0.0, 0.0, 0.01] {
            b.extend(v.to_le_bytes());
        }
        for v in camera_matrices() {
            b.extend(v.to_le_bytes());
        }
        return b;
    }
    ros1_string(&mut b, m.encoding);
    b.push(0);
    b.extend((W * m.bytes_per_pixel).to_le_bytes());
    let p = pixels(m);
    b.extend((p.len() as u32).to_le_bytes());
    b.extend(p);
    b
}

/// K, R and P of the CameraInfo.
fn camera_matrices() -> Vec<f64> {
    let k = [6.0, 0.0, 4.0, 0.0, 6.0, 3.0, 0.0, 0.0, 1.0];
    let r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let p = [6.0, 0.0, 4.0, 0.0, 0.0, 6.0, 3.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    [&k[..], &r[..], &p[..]].concat()
}

// ---- CDR serialisation: little-endian, fields aligned to their size after the 4-byte
// encapsulation header ----

struct CdrOut(Vec<u8>);

impl CdrOut {
    fn new() -> Self {
        CdrOut(vec![0, 1, 0, 0])
    }
    fn align(&mut self, n: usize) {
        while (self.0.len() - 4) % n != 0 {
            self.0.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend(v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.0.extend(v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend(s.as_bytes());
        self.0.push(0);
    }
}

fn cdr_message(m: &Msg) -> Vec<u8> {
    let mut c = CdrOut::new();
    c.u32(m.sec);
    c.u32(m.nsec);
    c.string("cam");
    c.u32(H);
    c.u32(W);
    if m.topic == INFO {
        c.string("plumb_bob");
        c.u32(5);
        for v in [0.1f64, -0.2, 0.0, 0.0, 0.01] {
            c.f64(v);
        }
        for v in camera_matrices() {
            c.f64(v);
        }
        return c.0;
    }
    c.string(m.encoding);
    c.0.push(0);
    c.u32(W * m.bytes_per_pixel);
    let p = pixels(m);
    c.u32(p.len() as u32);
    c.0.extend(p);
    c.0
}

// ---- ROS 1 bag (format 2.0) ----

fn record(out: &mut Vec<u8>, fields: &[(&str, &[u8])], data: &[u8]) {
    let mut header = Vec::new();
    for (name, value) in fields {
        header.extend(((name.len() + 1 + value.len()) as u32).to_le_bytes());
        header.extend(name.as_bytes());
        header.push(b'=');
        header.extend(*value);
    }
    out.extend((header.len() as u32).to_le_bytes());
    out.extend(header);
    out.extend((data.len() as u32).to_le_bytes());
    out.extend(data);
}

fn connection_record(out: &mut Vec<u8>, conn: u32, topic: &str, ty: &str) {
    let mut data = Vec::new();
    for (name, value) in [("topic", topic), ("type", ty), ("md5sum", "*")] {
        data.extend(((name.len() + 1 + value.len()) as u32).to_le_bytes());
        data.extend(name.as_bytes());
        data.push(b'=');
        data.extend(value.as_bytes());
    }
    record(
        out,
        &[
            ("op", &[0x07]),
            ("conn", &conn.to_le_bytes()),
            ("topic", topic.as_bytes()),
        ],
        &data,
    );
}

fn ros1_bag(compression: &str) -> Vec<u8> {
    let msgs = messages();
    let topics = [DEPTH, RGB, THERMAL, INFO];
    let conn_of = |t: &str| topics.iter().position(|x| *x == t).unwrap() as u32;
    let mut chunk = Vec::new();
    for (i, t) in topics.iter().enumerate() {
        let ty = if *t == INFO { INFO_TYPE } else { IMAGE_TYPE };
        connection_record(&mut chunk, i as u32, t, ty);
    }
    for m in &msgs {
        let time = u64::from(m.sec) | (u64::from(m.nsec) << 32);
        record(
            &mut chunk,
            &[
                ("op", &[0x02]),
                ("conn", &conn_of(m.topic).to_le_bytes()),
                ("time", &time.to_le_bytes()),
            ],
            &ros1_message(m),
        );
    }
    let packed = match compression {
        "none" => chunk.clone(),
        "bz2" => {
            let mut e = bzip2::write::BzEncoder::new(Vec::new(), bzip2::Compression::fast());
            e.write_all(&chunk).unwrap();
            e.finish().unwrap()
        }
        "lz4" => {
            let mut e = lz4::EncoderBuilder::new().build(Vec::new()).unwrap();
            e.write_all(&chunk).unwrap();
            let (out, r) = e.finish();
            r.unwrap();
            out
        }
        other => panic!("{other}"),
    };
    let mut body = Vec::new();
    record(
        &mut body,
        &[
            ("op", &[0x05]),
            ("compression", compression.as_bytes()),
            ("size", &(chunk.len() as u32).to_le_bytes()),
        ],
        &packed,
    );
    // The index section: connections again and the chunk info (the reader skips it).
    let mut index = Vec::new();
    for (i, t) in topics.iter().enumerate() {
        let ty = if *t == INFO { INFO_TYPE } else { IMAGE_TYPE };
        connection_record(&mut index, i as u32, t, ty);
    }
    let header_fields = |index_pos: u64| {
        let mut h = Vec::new();
        record(
            &mut h,
            &[
                ("op", &[0x03]),
                ("index_pos", &index_pos.to_le_bytes()),
                ("conn_count", &(topics.len() as u32).to_le_bytes()),
                ("chunk_count", &1u32.to_le_bytes()),
            ],
            b"    ",
        );
        h
    };
    let header_len = header_fields(0).len();
    let index_pos = (13 + header_len + body.len()) as u64;
    let mut out = b"#ROSBAG V2.0\n".to_vec();
    out.extend(header_fields(index_pos));
    out.extend(body);
    let chunk_pos = 13 + header_len as u64;
    record(
        &mut index,
        &[
            ("op", &[0x06]),
            ("ver", &1u32.to_le_bytes()),
            ("chunk_pos", &chunk_pos.to_le_bytes()),
            ("count", &(topics.len() as u32).to_le_bytes()),
        ],
        &[],
    );
    out.extend(index);
    out
}

// ---- MCAP ----

fn mcap_bag(compressed: bool, encoding: &str) -> Vec<u8> {
    let mut cursor = std::io::Cursor::new(Vec::new());
    {
        let options = mcap::WriteOptions::new()
            .compression(if compressed {
                Some(mcap::Compression::Zstd)
            } else {
                None
            })
            .chunk_size(Some(600));
        let mut w = options.create(&mut cursor).unwrap();
        let schema_encoding = if encoding == "cdr" {
            "ros2msg"
        } else {
            "ros1msg"
        };
        let mut channels = BTreeMap::new();
        for t in [DEPTH, RGB, THERMAL, INFO] {
            let ty = if t == INFO {
                "sensor_msgs/msg/CameraInfo"
            } else {
                "sensor_msgs/msg/Image"
            };
            let schema = w.add_schema(ty, schema_encoding, b"").unwrap();
            let id = w
                .add_channel(schema, t, encoding, &BTreeMap::new())
                .unwrap();
            channels.insert(t, id);
        }
        for (i, m) in messages().iter().enumerate() {
            let data = if encoding == "cdr" {
                cdr_message(m)
            } else {
                ros1_message(m)
            };
            let time = u64::from(m.sec) * 1_000_000_000 + u64::from(m.nsec);
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channels[m.topic],
                    sequence: i as u32,
                    log_time: time,
                    publish_time: time,
                },
                &data,
            )
            .unwrap();
        }
        w.finish().unwrap();
    }
    cursor.into_inner()
}

// ---- ROS 2 sqlite3 ----

fn db3_bag(dir: &Path) -> Vec<u8> {
    let path = dir.join("seed.db3");
    let _ = std::fs::remove_file(&path);
    {
        let db = rusqlite::Connection::open(&path).unwrap();
        db.execute_batch(
            "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, \
             serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
             CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, \
             timestamp INTEGER NOT NULL, data BLOB NOT NULL);",
        )
        .unwrap();
        let topics = [DEPTH, RGB, THERMAL, INFO];
        for (i, t) in topics.iter().enumerate() {
            let ty = if *t == INFO {
                "sensor_msgs/msg/CameraInfo"
            } else {
                "sensor_msgs/msg/Image"
            };
            db.execute(
                "INSERT INTO topics VALUES (?1, ?2, ?3, 'cdr', '')",
                rusqlite::params![i as i64 + 1, t, ty],
            )
            .unwrap();
        }
        for m in messages() {
            let id = topics.iter().position(|t| *t == m.topic).unwrap() as i64 + 1;
            let time = i64::from(m.sec) * 1_000_000_000 + i64::from(m.nsec);
            db.execute(
                "INSERT INTO messages(topic_id, timestamp, data) VALUES (?1, ?2, ?3)",
                rusqlite::params![id, time, cdr_message(&m)],
            )
            .unwrap();
        }
    }
    std::fs::read(&path).unwrap()
}

fn metadata_yaml(file: &str) -> String {
    format!(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n  \
         duration:\n    nanoseconds: 33333333\n  message_count: 7\n  \
         compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    \
         - {file}\n  files:\n    - path: {file}\n      message_count: 7\n"
    )
}

fn options() -> FrameOptions {
    FrameOptions {
        topics: Topics {
            rgb: RGB.into(),
            depth: DEPTH.into(),
            thermal: Some(THERMAL.into()),
        },
        max_time_diff: 0.02,
        depth_factor: 1000.0,
        thermal_scale: None,
        thermal_counts: false,
        sizes: None,
    }
}

/// Everything a user's bag goes through; returns the frames read (errors are fine).
fn read_everything(path: PathBuf) -> usize {
    let mut frames_read = 0;
    if let Ok(mut frames) = BagFrames::open(&path, &options(), &mut |_| {}) {
        for i in 0..frames.len() {
            if frames.frame(i).is_ok() {
                frames_read += 1;
            }
        }
    }
    if let Ok(mut reader) = BagReader::open(&path) {
        while let Ok(Some(_)) = reader.next_message() {}
    }
    if let Ok(info) = bag_info(&path, &mut |_| {}) {
        let _ = info.to_text();
    }
    let _ = first_camera_infos(&path, &[INFO]);
    frames_read
}

/// A bag written here must read whole, or the fuzzing starts from nothing.
fn check_seed(path: &Path, bytes: &[u8], what: &str) {
    std::fs::write(path, bytes).unwrap();
    let frames = read_everything(path.to_path_buf());
    assert_eq!(frames, 2, "{what}: the undamaged bag gives {frames} frames");
    let infos = first_camera_infos(path, &[INFO]).unwrap();
    assert_eq!(infos[0].k[0], 6.0, "{what}");
}

/// `CASES` mutations of `seed` (plus a few random files with the container's magic) written
/// to `path` and read back.
fn fuzz_file(what: &str, path: &Path, seed: &[u8], magic: &[u8], rng_seed: u64) {
    check_seed(path, seed, what);
    let mut m = Mutator::new(rng_seed);
    for case in 0..CASES {
        let bytes = if case % 20 == 19 {
            let mut b = magic.to_vec();
            b.extend(m.random_bytes(600));
            b
        } else {
            m.mutate(seed)
        };
        std::fs::write(path, &bytes).unwrap();
        let name = format!("{what} case {case}");
        let p = path.to_path_buf();
        let before = peak_rss();
        guarded(&name, Some(&bytes), move || read_everything(p));
        let grown = peak_rss().saturating_sub(before);
        if grown >= RSS_BOUND {
            let kept = mutate::keep_failure(&name, &bytes);
            panic!("{name}: peak RSS grew by {grown} bytes (input kept as {kept:?})");
        }
    }
}

#[test]
fn ros1_bags_survive_mutation() {
    let dir = tempfile::tempdir().unwrap();
    for (i, compression) in ["none", "bz2", "lz4"].iter().enumerate() {
        let path = dir.path().join(format!("fuzz-{compression}.bag"));
        fuzz_file(
            &format!("ROS 1 bag ({compression})"),
            &path,
            &ros1_bag(compression),
            b"#ROSBAG V2.0\n",
            0xb4_6000 + i as u64,
        );
    }
}

#[test]
fn mcap_files_survive_mutation() {
    let dir = tempfile::tempdir().unwrap();
    for (i, (compressed, encoding)) in [(false, "cdr"), (true, "cdr"), (false, "ros1")]
        .into_iter()
        .enumerate()
    {
        let path = dir.path().join(format!("fuzz-{i}.mcap"));
        fuzz_file(
            &format!("MCAP (compressed {compressed}, {encoding})"),
            &path,
            &mcap_bag(compressed, encoding),
            b"\x89MCAP0\r\n",
            0x3ca9_0000 + i as u64,
        );
    }
}

#[test]
fn db3_files_survive_mutation() {
    let dir = tempfile::tempdir().unwrap();
    let seed = db3_bag(dir.path());
    let path = dir.path().join("fuzz.db3");
    fuzz_file("db3", &path, &seed, b"SQLite format 3\0", 0xdb3);
}

#[test]
fn ros2_bag_folder_metadata_survives_mutation() {
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("bag");
    std::fs::create_dir_all(&folder).unwrap();
    std::fs::write(folder.join("bag_0.db3"), db3_bag(dir.path())).unwrap();
    let yaml = metadata_yaml("bag_0.db3");
    let meta = folder.join("metadata.yaml");
    std::fs::write(&meta, &yaml).unwrap();
    assert_eq!(read_everything(folder.clone()), 2, "the undamaged folder");
    let mut m = Mutator::new(0x3e7a);
    for case in 0..CASES {
        let bytes = m.mutate_text(&yaml);
        std::fs::write(&meta, &bytes).unwrap();
        let name = format!("metadata.yaml case {case}");
        let f = folder.clone();
        guarded(&name, Some(&bytes), move || read_everything(f));
    }
}

/// Each length field of a ROS 1 bag's chunk header and record set to a huge value: a clean
/// error, nothing allocated by the announced size.
#[test]
fn ros1_chunk_sizes_from_the_file_allocate_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.bag");
    for compression in ["bz2", "lz4"] {
        let good = ros1_bag(compression);
        // The chunk header's `size` field: the u32 after `size=`.
        let at = good.windows(5).position(|w| w == b"size=").unwrap() + 5;
        for value in [u32::MAX, 1 << 31] {
            let mut bad = good.clone();
            bad[at..at + 4].copy_from_slice(&value.to_le_bytes());
            std::fs::write(&path, &bad).unwrap();
            let before = peak_rss();
            let mut reader = BagReader::open(&path).unwrap();
            let err = loop {
                match reader.next_message() {
                    Ok(Some(_)) => continue,
                    Ok(None) => panic!("{compression}: a chunk of {value} bytes read"),
                    Err(e) => break e.to_string(),
                }
            };
            let grown = peak_rss().saturating_sub(before);
            println!(
                "{compression} size {value}: {err} (peak RSS +{} kB)",
                grown >> 10
            );
            assert!(err.contains("huge.bag") && err.contains("chunk"), "{err}");
            assert!(grown < RSS_BOUND, "peak RSS grew by {grown} bytes");
        }
    }
}

/// A CDR string or sequence length of 4 GB in a small message: a clean error, not a 4 GB
/// zeroed buffer.
#[test]
fn cdr_lengths_from_the_message_allocate_nothing() {
    use rdh_bag::msg::{decode_camera_info, decode_header, decode_image};
    use rdh_bag::reader::Serialization;
    let info = cdr_message(&messages()[6]);
    let image = cdr_message(&messages()[0]);
    // frame_id's length sits after the stamp; the image data's length 4 bytes before its
    // pixels; CameraInfo's D count after its distortion model string.
    let mut frame_id = image.clone();
    frame_id[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
    let mut data_len = image.clone();
    let n = (W * H * 2) as usize;
    let at = data_len.len() - n - 4;
    data_len[at..at + 4].copy_from_slice(&0xffff_fff0u32.to_le_bytes());
    let mut d_len = info.clone();
    let at = d_len.windows(10).position(|w| w == b"plumb_bob\0").unwrap() + 12;
    d_len[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    let before = peak_rss();
    let errors = [
        decode_header(&frame_id, Serialization::Cdr).unwrap_err(),
        decode_image(&data_len, Serialization::Cdr).unwrap_err(),
        decode_camera_info(&d_len, Serialization::Cdr).unwrap_err(),
    ];
    let grown = peak_rss().saturating_sub(before);
    for e in &errors {
        println!("{e}");
        assert!(e.contains("CDR"), "{e}");
    }
    assert!(grown < RSS_BOUND, "peak RSS grew by {grown} bytes");
    // The undamaged messages decode.
    assert_eq!(
        decode_camera_info(&info, Serialization::Cdr)
            .unwrap()
            .d
            .len(),
        5
    );
    assert_eq!(
        decode_image(&image, Serialization::Cdr).unwrap().data.len(),
        n
    );
}

/// An MCAP record length of 2^40 in a small file: a clean error, no buffer of that size.
#[test]
fn mcap_record_lengths_from_the_file_allocate_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.mcap");
    let good = mcap_bag(false, "cdr");
    // After the 8-byte magic: the header record (opcode, u64 length), then the first schema.
    let first = 8 + 1 + 8 + u64::from_le_bytes(good[9..17].try_into().unwrap()) as usize;
    for at in [9, first + 1] {
        let mut bad = good.clone();
        bad[at..at + 8].copy_from_slice(&(1u64 << 40).to_le_bytes());
        std::fs::write(&path, &bad).unwrap();
        let before = peak_rss();
        let mut reader = BagReader::open(&path).unwrap();
        let err = loop {
            match reader.next_message() {
                Ok(Some(_)) => continue,
                Ok(None) => break None,
                Err(e) => break Some(e.to_string()),
            }
        };
        let grown = peak_rss().saturating_sub(before);
        println!(
            "record length 2^40 at byte {at}: {err:?} (peak RSS +{} kB)",
            grown >> 10
        );
        let err = err.expect("a record of 2^40 bytes read");
        assert!(err.contains("huge.mcap"), "{err}");
        assert!(grown < RSS_BOUND, "peak RSS grew by {grown} bytes");
    }
}

/// Width and height both 2^32 - 1 in a raw image message: the size check's message once
/// multiplied them in 64 bits and overflowed (a panic in checked builds).
#[test]
fn raw_image_with_the_largest_width_and_height_is_a_clean_error() {
    use rdh_bag::decode::{depth, rgb, thermal};
    use rdh_bag::reader::{Serialization, TopicInfo};
    for serialization in [Serialization::Ros1, Serialization::Cdr] {
        let m = &messages()[0];
        let mut bytes = match serialization {
            Serialization::Ros1 => ros1_message(m),
            Serialization::Cdr => cdr_message(m),
        };
        // height and width follow the header: find them by their values.
        let at = bytes
            .windows(8)
            .position(|w| w[..4] == H.to_le_bytes() && w[4..] == W.to_le_bytes())
            .unwrap();
        bytes[at..at + 8].fill(0xff);
        let topic = TopicInfo {
            name: DEPTH.into(),
            msg_type: IMAGE_TYPE.into(),
            serialization,
        };
        let errors = [
            depth(&bytes, &topic, 1000.0).unwrap_err(),
            rgb(&bytes, &topic).unwrap_err(),
            thermal(&bytes, &topic, None, false).unwrap_err(),
        ];
        for e in errors {
            println!("{e}");
        }
    }
}

/// Found by the MCAP fuzzing: a record longer than the uncompressed chunk that holds it made
/// the `mcap` crate's reader underflow a counter (a panic in checked builds). The bag is
/// reported damaged instead.
#[test]
fn mcap_record_overrunning_its_chunk_is_reported_as_damage() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz_cases/mcap_record_overruns_chunk.mcap");
    let mut reader = BagReader::open(&path).unwrap();
    let err = loop {
        match reader.next_message() {
            Ok(Some(_)) => continue,
            Ok(None) => panic!("the damaged file read to its end"),
            Err(e) => break e.to_string(),
        }
    };
    println!("{err}");
    assert!(err.contains("mcap_record_overruns_chunk.mcap"), "{err}");
    // Reading on after the damage gives the end, not another panic.
    assert!(matches!(reader.next_message(), Ok(None) | Err(_)));
    assert_eq!(read_everything(path.clone()), 0);
}
