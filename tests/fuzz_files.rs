//! Fuzz tests of the root crate's file parsers: the settings file, the sparse map file (with
//! the checksum left stale and recomputed, so both the check and the parser behind it are
//! exercised), the DBoW2 vocabulary, and the run folder `rdhslam map` reads (run.json and
//! KeyFrameTrajectory.txt). Inputs come from a fixed seed; each case must return within the
//! hang limit, errors must name the file, and the map and vocabulary loaders must not
//! allocate by counts the file cannot hold.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
#[path = "common/mutate.rs"]
mod mutate;

use common::{rdhslam, synth};
use mutate::{guarded, peak_rss, Mutator, RSS_BOUND};
use rdhslam::core::Rig;
use rdhslam::dense::rebuild::{rebuild_map, run_config_of};
use rdhslam::dense::DenseSettings;
use rdhslam::pipeline::settings::RunSettings;
use rdhslam::slam::{Pinhole, SlamSettings, SlamSystem, TrainOptions, Vocabulary};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const SETTINGS_CASES: usize = 2000;
const MAP_CASES: usize = 400;
const VOCABULARY_CASES: usize = 1000;
const RUN_JSON_CASES: usize = 1000;
const TRAJECTORY_CASES: usize = 30;

/// An error must say which file it is about.
fn names_file(err: &str, path: &Path, case: &str) {
    assert!(
        err.contains(&path.display().to_string()),
        "{case}: the error does not name {}: {err}",
        path.display()
    );
}

#[test]
fn settings_parser_survives_mutated_and_random_files() {
    let seed = RunSettings::default().to_yaml();
    let shipped =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("config/settings.yaml"))
            .unwrap();
    let seeds = [seed, shipped];
    let path = Path::new("fuzz/settings.yaml");
    let mut m = Mutator::new(0x5e77_1265);
    let mut accepted = 0;
    for case in 0..SETTINGS_CASES {
        let text = if case % 10 == 9 {
            String::from_utf8_lossy(&m.random_bytes(400)).into_owned()
        } else {
            m.mutate_str(&seeds[case % 2])
        };
        let name = format!("settings case {case}");
        let input = text.clone();
        let result = guarded(&name, Some(text.as_bytes()), move || {
            RunSettings::parse(&input, Path::new("fuzz/settings.yaml"))
                .map_err(|e| format!("{e:#}"))
        });
        match result {
            Ok(_) => accepted += 1,
            Err(e) => names_file(&e, path, &name),
        }
    }
    println!("settings: {SETTINGS_CASES} cases, {accepted} still parse");
}

// ---- The map file ----

/// A short deterministic run of a synthetic sequence: its saved map, run folder and setup.
struct Fixture {
    _dir: tempfile::TempDir,
    run: PathBuf,
    map: Vec<u8>,
    settings: SlamSettings,
    vocabulary: Vocabulary,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let seq = dir.path().join("static");
        synth(&seq, "static", 8, &["--scale", "0.5"]);
        let run = dir.path().join("run");
        let map = dir.path().join("map.rdhmap");
        rdhslam(&[
            "run",
            seq.to_str().unwrap(),
            run.to_str().unwrap(),
            "--deterministic",
            "--no-map",
            "-q",
            "--save-map",
            map.to_str().unwrap(),
        ]);
        let rig = Rig::read(&seq.join("calibration.yaml")).unwrap();
        let camera = Pinhole {
            fx: rig.depth.fx,
            fy: rig.depth.fy,
            cx: rig.depth.cx,
            cy: rig.depth.cy,
        };
        let run_settings = RunSettings::default();
        Fixture {
            run,
            map: std::fs::read(&map).unwrap(),
            settings: run_settings.slam_settings(camera, rig.depth.width, rig.depth.height, true),
            vocabulary: Vocabulary::load(&run_settings.vocabulary).unwrap(),
            _dir: dir,
        }
    })
}

/// FNV-1a 64, the map file's checksum over the payload.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

const HEADER: usize = 20;

/// Rewrite the payload length and checksum after editing the payload, so the damage reaches
/// the parser behind the checks.
fn reseal(bytes: &mut [u8]) {
    if bytes.len() < HEADER + 8 {
        return;
    }
    let payload = bytes.len() - HEADER - 8;
    bytes[12..20].copy_from_slice(&(payload as u64).to_le_bytes());
    let sum = fnv1a(&bytes[HEADER..HEADER + payload]);
    let n = bytes.len();
    bytes[n - 8..].copy_from_slice(&sum.to_le_bytes());
}

/// Where the structural fields of a map file are (cpp/include/rdh/map/map_io.h).
#[derive(Default)]
struct Layout {
    /// u64 counts.
    counts: Vec<usize>,
    /// i64 ids and references (keyframe, parent, child, connection, point, observation).
    ids: Vec<usize>,
    /// u64 keypoint indices of observations.
    indices: Vec<usize>,
    /// i32 pyramid levels.
    levels: Vec<usize>,
    /// u8 flags.
    flags: Vec<usize>,
    /// f64 fields that must be finite (pose entries, positions).
    reals: Vec<usize>,
}

fn layout(b: &[u8]) -> Layout {
    let u64_at = |p: usize| u64::from_le_bytes(b[p..p + 8].try_into().unwrap()) as usize;
    let mut l = Layout::default();
    let mut p = HEADER + 64 + 12 + 16;
    l.ids.extend([p, p + 8]);
    p += 16;
    l.counts.push(p);
    let keyframes = u64_at(p);
    p += 8;
    for _ in 0..keyframes {
        l.ids.extend([p, p + 8]);
        p += 24;
        l.reals.push(p);
        p += 96;
        // Bad flag, map id, gap and anchor flags, parent.
        l.flags.push(p);
        l.ids.push(p + 1);
        l.flags.extend([p + 9, p + 10]);
        l.ids.push(p + 11);
        p += 19;
        l.reals.push(p + 8 * 3);
        p += 96;
        for item in [8, 12] {
            l.counts.push(p);
            let n = u64_at(p);
            p += 8;
            for _ in 0..n {
                l.ids.push(p);
                p += item;
            }
        }
        l.counts.push(p);
        let n = u64_at(p);
        p += 8;
        for _ in 0..n {
            l.reals.push(p);
            l.levels.push(p + 8);
            p += 24 + 32 + 16;
            l.flags.push(p);
            l.ids.push(p + 1);
            p += 9;
        }
    }
    l.counts.push(p);
    let points = u64_at(p);
    p += 8;
    for _ in 0..points {
        l.ids.push(p);
        l.reals.push(p + 8);
        p += 8 + 24 + 32 + 24 + 16;
        l.ids.extend([p, p + 8]);
        p += 16 + 8;
        l.flags.push(p);
        p += 1 + 8;
        l.counts.push(p);
        let n = u64_at(p);
        p += 8;
        for _ in 0..n {
            l.ids.push(p);
            l.indices.push(p + 8);
            p += 16;
        }
    }
    assert_eq!(p, b.len() - 8, "the layout walk does not match the file");
    l
}

/// One structure-aware mutation: a count, id, index, level, flag or real set to a value that
/// breaks it.
fn mutate_field(m: &mut Mutator, l: &Layout, b: &mut [u8]) {
    let pick = |m: &mut Mutator, v: &[usize]| v[m.below(v.len())];
    let put8 = |b: &mut [u8], at: usize, v: u64| b[at..at + 8].copy_from_slice(&v.to_le_bytes());
    match m.below(6) {
        0 => {
            let at = pick(m, &l.counts);
            let n = u64::from_le_bytes(b[at..at + 8].try_into().unwrap());
            let v = [
                0,
                n.wrapping_sub(1),
                n + 1,
                n * 2,
                u64::MAX,
                1 << 31,
                1 << 60,
                (b.len() / 8) as u64,
            ];
            put8(b, at, v[m.below(v.len())]);
        }
        1 => {
            let at = pick(m, &l.ids);
            let other = pick(m, &l.ids);
            let copied = u64::from_le_bytes(b[other..other + 8].try_into().unwrap());
            let v = [
                u64::MAX, // kNone
                0,
                copied,
                copied.wrapping_add(1),
                1 << 40,
                i64::MIN as u64,
                i64::MAX as u64,
            ];
            put8(b, at, v[m.below(v.len())]);
        }
        2 if !l.indices.is_empty() => {
            let at = pick(m, &l.indices);
            let v = [u64::MAX, 1 << 32, 5000, 0];
            put8(b, at, v[m.below(v.len())]);
        }
        3 => {
            let at = pick(m, &l.levels);
            let v: [i32; 5] = [-1, 8, 100, i32::MIN, i32::MAX];
            b[at..at + 4].copy_from_slice(&v[m.below(v.len())].to_le_bytes());
        }
        4 => {
            let at = pick(m, &l.flags);
            b[at] = [0, 1, 2, 0xff][m.below(4)];
        }
        _ => {
            let at = pick(m, &l.reals);
            let v = [f64::NAN, f64::INFINITY, -f64::INFINITY, 1e308, -0.0, 1e-310];
            put8(b, at, v[m.below(v.len())].to_bits());
        }
    }
}

/// Load `bytes` (written to `path`) into a fresh system set up as the pipeline does.
fn load_map(f: &'static Fixture, path: &Path, bytes: &[u8]) -> Result<(), String> {
    std::fs::write(path, bytes).unwrap();
    let p = path.to_path_buf();
    let name = format!("map {}", path.display());
    guarded(&name, Some(bytes), move || {
        let mut slam = SlamSystem::new(&f.settings).unwrap();
        slam.set_vocabulary(&f.vocabulary).unwrap();
        slam.load_map(&p, false).map_err(|e| e.to_string())
    })
}

#[test]
fn map_loader_survives_mutated_files_with_and_without_a_valid_checksum() {
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fuzz.rdhmap");
    load_map(f, &path, &f.map).expect("the saved map loads");
    let l = layout(&f.map);
    println!(
        "map of {} bytes: {} counts, {} ids, {} levels",
        f.map.len(),
        l.counts.len(),
        l.ids.len(),
        l.levels.len()
    );
    let mut m = Mutator::new(0x3a9_f11e);
    let (mut loaded, mut checksum_errors) = (0, 0);
    for case in 0..MAP_CASES {
        let mut bytes = f.map.clone();
        match case % 4 {
            // Byte-level damage the checksum must catch.
            0 => bytes = m.mutate(&bytes),
            // Byte-level damage behind a valid checksum.
            1 => {
                bytes = m.mutate(&bytes);
                reseal(&mut bytes);
            }
            // Fields that break the structure, behind a valid checksum.
            _ => {
                for _ in 0..1 + m.below(3) {
                    mutate_field(&mut m, &l, &mut bytes);
                }
                reseal(&mut bytes);
            }
        }
        let before = peak_rss();
        match load_map(f, &path, &bytes) {
            Ok(()) => loaded += 1,
            Err(e) => {
                names_file(&e, &path, &format!("map case {case}"));
                checksum_errors += usize::from(e.contains("checksum"));
            }
        }
        let grown = peak_rss().saturating_sub(before);
        if grown >= RSS_BOUND {
            let kept = mutate::keep_failure(&format!("map case {case}"), &bytes);
            panic!("map case {case}: peak RSS grew by {grown} bytes (input kept as {kept:?})");
        }
    }
    println!("map: {MAP_CASES} cases, {loaded} loaded, {checksum_errors} stopped by the checksum");
}

/// Every count field set to 2^31, 2^60 and u64::MAX behind a valid checksum: a clean error
/// naming the file, and no allocation by the count.
#[test]
fn map_counts_far_beyond_the_file_are_refused_without_allocating() {
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.rdhmap");
    let l = layout(&f.map);
    for (i, &at) in l.counts.iter().enumerate() {
        // The first few counts and a spread of the rest (a map has thousands).
        if i > 8 && i % (l.counts.len() / 8).max(1) != 0 {
            continue;
        }
        for value in [1u64 << 31, 1 << 60, u64::MAX] {
            let mut bytes = f.map.clone();
            bytes[at..at + 8].copy_from_slice(&value.to_le_bytes());
            reseal(&mut bytes);
            let before = peak_rss();
            let err = load_map(f, &path, &bytes).expect_err("a huge count loaded");
            let grown = peak_rss().saturating_sub(before);
            names_file(&err, &path, "huge count");
            assert!(
                err.contains("corrupt count") || err.contains("truncated"),
                "count {value} at byte {at}: {err}"
            );
            assert!(
                grown < RSS_BOUND,
                "count {value} at byte {at}: peak RSS +{grown} bytes"
            );
        }
    }
    // The header's payload length: huge, with the checksum of the real payload.
    let mut bytes = f.map.clone();
    bytes[12..20].copy_from_slice(&(1u64 << 60).to_le_bytes());
    let err = load_map(f, &path, &bytes).unwrap_err();
    names_file(&err, &path, "huge payload length");
    assert!(err.contains("truncated"), "{err}");
}

/// A culled keyframe whose parent exists but itself names a parent that does not: refused
/// as a dangling reference naming the file, not a bare container error.
#[test]
fn map_with_a_dangling_grandparent_is_refused_with_a_clear_error() {
    let f = fixture();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("grandparent.rdhmap");
    let l = layout(&f.map);
    let u64_at = |b: &[u8], p: usize| u64::from_le_bytes(b[p..p + 8].try_into().unwrap());
    let kf_count_at = l.counts[0];
    let keyframes = u64_at(&f.map, kf_count_at);
    assert!(keyframes >= 2, "the fixture map has {keyframes} keyframes");
    // A keyframe record: id, frame index, timestamp, pose, bad flag, parent, ...; the first
    // one starts after the count, the second after the first one's keypoints (the first
    // keyframe's counts are children, connections, keypoints: layout counts 1 to 3).
    let first_id = u64_at(&f.map, kf_count_at + 8);
    let (flag0, parent0) = (l.flags[0], l.flags[0] + 1);
    let kp_count_at = l.counts[3];
    let keypoints = u64_at(&f.map, kp_count_at) as usize;
    let second_start = kp_count_at + 8 + keypoints * (24 + 32 + 16 + 9);
    let second_id = u64_at(&f.map, second_start);
    let second_flag = second_start + 24 + 96;
    let mut bytes = f.map.clone();
    // keyframe 0 culled, parent = keyframe 1; keyframe 1 culled, parent = an unknown id.
    bytes[flag0] = 1;
    bytes[parent0..parent0 + 8].copy_from_slice(&second_id.to_le_bytes());
    bytes[second_flag] = 1;
    bytes[second_flag + 1..second_flag + 9].copy_from_slice(&(first_id + 1000).to_le_bytes());
    reseal(&mut bytes);
    let err = load_map(f, &path, &bytes).unwrap_err();
    println!("{err}");
    names_file(&err, &path, "dangling grandparent");
    assert!(err.contains("parent"), "{err}");
}

// ---- The vocabulary ----

/// A small trained vocabulary's text (k = 4, L = 3).
fn small_vocabulary_text(dir: &Path) -> String {
    let mut m = Mutator::new(0x70c);
    let images: Vec<Vec<u8>> = (0..6).map(|_| m.bytes(32 * 80)).collect();
    let v = Vocabulary::train(
        &images,
        &TrainOptions {
            branching: 4,
            depth: 3,
            ..TrainOptions::default()
        },
    )
    .unwrap();
    let path = dir.join("small.txt");
    v.save(&path).unwrap();
    std::fs::read_to_string(&path).unwrap()
}

/// Load the vocabulary at `path` and, when it loads, use it.
fn load_vocabulary(name: &str, path: &Path, bytes: &[u8]) -> Result<(), String> {
    std::fs::write(path, bytes).unwrap();
    let p = path.to_path_buf();
    guarded(name, Some(bytes), move || {
        let v = Vocabulary::load(&p).map_err(|e| e.to_string())?;
        let descriptors: Vec<u8> = (0..32 * 20).map(|i| (i * 131 % 251) as u8).collect();
        let a = v.bow(&descriptors).map_err(|e| e.to_string())?;
        let b = v.bow(&descriptors[32..]).map_err(|e| e.to_string())?;
        let s = v.score(&a, &b);
        assert!(
            (0.0..=1.0 + 1e-9).contains(&s) || a.is_empty() || b.is_empty(),
            "score {s}"
        );
        Ok(())
    })
}

#[test]
fn vocabulary_loader_survives_mutated_and_random_files() {
    let dir = tempfile::tempdir().unwrap();
    let seed = small_vocabulary_text(dir.path());
    let path = dir.path().join("fuzz-voc.txt");
    load_vocabulary("seed", &path, seed.as_bytes()).expect("the trained vocabulary loads");
    println!("vocabulary of {} bytes", seed.len());
    let mut m = Mutator::new(0xdb02);
    let mut loaded = 0;
    for case in 0..VOCABULARY_CASES {
        let bytes = match case % 10 {
            9 => m.random_bytes(500),
            // A header from the mutator on the real nodes.
            8 => {
                let (head, rest) = seed.split_once('\n').unwrap();
                let mut b = m.mutate_text(head);
                b.push(b'\n');
                b.extend(rest.as_bytes());
                b
            }
            _ => m.mutate_text(&seed),
        };
        let name = format!("vocabulary case {case}");
        match load_vocabulary(&name, &path, &bytes) {
            Ok(()) => loaded += 1,
            Err(e) => names_file(&e, &path, &name),
        }
    }
    println!("vocabulary: {VOCABULARY_CASES} cases, {loaded} loaded");
}

/// Huge numbers where the format has counts and ids (the header's k and L, a parent id):
/// refused by value, nothing allocated by them.
#[test]
fn vocabulary_with_huge_header_numbers_is_refused_without_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let seed = small_vocabulary_text(dir.path());
    let path = dir.path().join("huge-voc.txt");
    let (_, nodes) = seed.split_once('\n').unwrap();
    let (first, rest) = nodes.split_once('\n').unwrap();
    let mut cases = Vec::new();
    for header in [
        "2147483648 3 0 0",
        "4 1152921504606846976 0 0",
        "-4 3 0 0",
        "4 3 0 0 0",
    ] {
        cases.push(format!("{header}\n{nodes}"));
    }
    let (_, fields) = first.split_once(' ').unwrap();
    for parent in ["2147483648", "1152921504606846976", "-1", "1"] {
        cases.push(format!("4 3 0 0\n{parent} {fields}\n{rest}"));
    }
    for (i, text) in cases.iter().enumerate() {
        let before = peak_rss();
        let err = load_vocabulary(&format!("huge {i}"), &path, text.as_bytes())
            .expect_err("a damaged vocabulary loaded");
        let grown = peak_rss().saturating_sub(before);
        println!("{err}");
        names_file(&err, &path, "huge header");
        assert!(grown < RSS_BOUND, "peak RSS +{grown} bytes");
    }
}

// ---- The run folder of `rdhslam map` ----

#[test]
fn run_record_reader_survives_mutated_run_json() {
    let f = fixture();
    let good = std::fs::read_to_string(f.run.join("run.json")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    std::fs::create_dir_all(&run).unwrap();
    let path = run.join("run.json");
    std::fs::write(&path, &good).unwrap();
    run_config_of(&run).expect("the run's own record reads");
    // The keys the reader uses, to aim part of the mutations at their values.
    let json: serde_json::Value = serde_json::from_str(&good).unwrap();
    let keys = [
        "mask",
        "settings_yaml",
        "sequence",
        "calibration",
        "deterministic",
    ];
    let mut m = Mutator::new(0x1a50);
    for case in 0..RUN_JSON_CASES {
        let bytes = if case % 3 == 0 {
            // The settings text inside the JSON, mutated as a settings file.
            let mut j = json.clone();
            let key = keys[m.below(keys.len())];
            let value = match &j[key] {
                serde_json::Value::String(s) => serde_json::Value::String(m.mutate_str(s)),
                _ => serde_json::Value::from(m.next_u64() as i64),
            };
            j[key] = value;
            if m.one_in(5) {
                j["input_topics"] = serde_json::json!({"rgb": 3, "thermal_kelvin_per_count": "x"});
            }
            serde_json::to_vec(&j).unwrap()
        } else {
            m.mutate_text(&good)
        };
        std::fs::write(&path, &bytes).unwrap();
        let name = format!("run.json case {case}");
        let r = run.clone();
        let result = guarded(&name, Some(&bytes), move || {
            run_config_of(&r).map(|_| ()).map_err(|e| format!("{e:#}"))
        });
        if let Err(e) = result {
            names_file(&e, &path, &name);
        }
    }
}

#[test]
fn map_rebuild_survives_mutated_keyframe_trajectories() {
    let f = fixture();
    let good = std::fs::read_to_string(f.run.join("KeyFrameTrajectory.txt")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    std::fs::create_dir_all(&run).unwrap();
    std::fs::copy(f.run.join("run.json"), run.join("run.json")).unwrap();
    let path = run.join("KeyFrameTrajectory.txt");
    let dense = DenseSettings {
        stride: 8,
        ..DenseSettings::default()
    };
    let mut m = Mutator::new(0x4eb);
    let mut rebuilt = 0;
    for case in 0..TRAJECTORY_CASES {
        let bytes = m.mutate_text(&good);
        std::fs::write(&path, &bytes).unwrap();
        let name = format!("KeyFrameTrajectory case {case}");
        let (r, d) = (run.clone(), dense.clone());
        match guarded(&name, Some(&bytes), move || {
            rebuild_map(&r, &d, |_, _| {})
                .map(|_| ())
                .map_err(|e| format!("{e:#}"))
        }) {
            Ok(()) => rebuilt += 1,
            Err(e) => names_file(&e, &path, &name),
        }
    }
    println!("KeyFrameTrajectory: {TRAJECTORY_CASES} cases, {rebuilt} rebuilt");
}
