//! The place-recognition vocabulary through the bridge: a small DBoW2-format file written by
//! hand loads (ORB-SLAM2's `ORBvoc.txt` format) and gives the words and weights it says;
//! truncated and malformed variants are rejected with errors naming the file and line;
//! training is deterministic and save -> load -> save is byte-identical; bag-of-words scores
//! on images: an image scores 1 against itself, more against a shifted copy than against a
//! different image (synthetic rectangles; the real 7-Scenes frames when the data is there).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::{to_gray, Rng};
use rdhslam::core::real_data::require_shared_data_dir;
use rdhslam::core::sequence::read_rgb;
use rdhslam::pipeline::settings::default_vocabulary;
use rdhslam::slam::{extract_orb, KeyframeDatabase, OrbSettings, TrainOptions, Vocabulary};
use std::path::Path;

/// A descriptor line: 32 equal bytes.
fn bytes(b: u8) -> String {
    vec![b.to_string(); 32].join(" ")
}

/// k = 2, L = 2: two inner nodes (all-zero and all-one centres), four words.
fn hand_file() -> String {
    format!(
        "2 2 0 0\n\
         0 0 {} 0\n\
         0 0 {} 0\n\
         1 1 {} 0.5\n\
         1 1 {} 0.7\n\
         2 1 {} 0.3\n\
         2 1 {} 1.2\n\n",
        bytes(0),
        bytes(255),
        bytes(0),
        bytes(0x0F),
        bytes(255),
        bytes(0xF0),
    )
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn load_err(dir: &Path, name: &str, text: &str) -> String {
    let p = write(dir, name, text);
    Vocabulary::load(&p).unwrap_err().to_string()
}

#[test]
fn hand_written_dbow2_file_loads_with_its_words_and_weights() {
    let dir = tempfile::tempdir().unwrap();
    let v = Vocabulary::load(&write(dir.path(), "voc.txt", &hand_file())).unwrap();
    let i = v.info();
    assert_eq!((i.branching, i.depth, i.words, i.nodes), (2, 2, 4, 7));
    // Word ids follow the leaf lines: 0 = zeros, 1 = 0x0F.., 2 = ones, 3 = 0xF0... A query
    // descends to the nearer centre at each level (0x07: zeros, then 0x0F; 0xF8: ones, 0xF0).
    let d = |b: u8| vec![b; 32];
    assert_eq!(v.bow(&d(0)).unwrap(), vec![(0, 1.0)]);
    assert_eq!(v.bow(&d(0x07)).unwrap(), vec![(1, 1.0)]);
    assert_eq!(v.bow(&d(0xF8)).unwrap(), vec![(3, 1.0)]);
    // Two words: TF-IDF weights 0.5 and 0.3, L1-normalised.
    let two = v.bow(&[d(0), d(255)].concat()).unwrap();
    assert_eq!(two.len(), 2);
    assert_eq!(two[0].0, 0);
    assert_eq!(two[1].0, 2);
    assert!((two[0].1 - 0.625).abs() < 1e-12 && (two[1].1 - 0.375).abs() < 1e-12);
    // L1 score: 1 - 0.5 |a - b|_1.
    assert!((v.score(&two, &two) - 1.0).abs() < 1e-12);
    let zero = v.bow(&d(0)).unwrap();
    assert!((v.score(&two, &zero) - 0.625).abs() < 1e-12);
    assert_eq!(v.score(&zero, &v.bow(&d(0xF8)).unwrap()), 0.0);
    assert!(
        v.bow(&[0u8; 31]).is_err(),
        "a partial descriptor is an error"
    );
}

#[test]
fn truncated_and_malformed_files_are_rejected_naming_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let good = hand_file();
    let lines: Vec<&str> = good.lines().collect();
    // Cut inside the last line.
    let e = load_err(dir.path(), "cut.txt", &good[..good.trim_end().len() - 20]);
    assert!(e.contains("cut.txt") && e.contains("line 7"), "{e}");
    // Cut at a line end: node 2 lost its children.
    let e = load_err(dir.path(), "short.txt", &(lines[..5].join("\n") + "\n"));
    assert!(e.contains("short.txt") && e.contains("no children"), "{e}");
    let e = load_err(dir.path(), "header.txt", &(lines[..1].join("\n") + "\n"));
    assert!(e.contains("no nodes"), "{e}");
    let e = load_err(dir.path(), "empty.txt", "");
    assert!(e.contains("empty.txt") && e.contains("line 1"), "{e}");
    let e = load_err(
        dir.path(),
        "type.txt",
        &good.replacen("2 2 0 0", "2 2 3 0", 1),
    );
    assert!(e.contains("line 1") && e.contains("L1"), "{e}");
    let e = load_err(
        dir.path(),
        "k.txt",
        &good.replacen("2 2 0 0", "99 2 0 0", 1),
    );
    assert!(e.contains("branching"), "{e}");
    let e = load_err(
        dir.path(),
        "byte.txt",
        &good.replacen("1 1 0 0", "1 1 256 0", 1),
    );
    assert!(e.contains("line 4") && e.contains("256"), "{e}");
    let e = load_err(
        dir.path(),
        "parent.txt",
        &good.replacen("\n2 1 255", "\n9 1 255", 1),
    );
    assert!(e.contains("line 6") && e.contains("parent"), "{e}");
    let e = load_err(
        dir.path(),
        "weight.txt",
        &good.replacen(" 0.5\n", " nan\n", 1),
    );
    assert!(e.contains("line 4") && e.contains("weight"), "{e}");
    let e = load_err(dir.path(), "text.txt", "hello world\n");
    assert!(e.contains("text.txt") && e.contains("header"), "{e}");
    let e = Vocabulary::load(&dir.path().join("missing.txt"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("missing.txt") && e.contains("cannot open"),
        "{e}"
    );
}

/// Descriptors of `n` synthetic images (random rectangles), one buffer per image.
fn synthetic_descriptors(n: usize, seed: u64) -> Vec<Vec<u8>> {
    (0..n)
        .map(|k| {
            let img = rectangles(320, 240, seed + k as u64, 0);
            extract_orb(&img, 320, 240, None, &OrbSettings::default())
                .unwrap()
                .descriptors
        })
        .collect()
}

#[test]
fn training_is_deterministic_and_save_load_round_trips_identically() {
    let dir = tempfile::tempdir().unwrap();
    let images = synthetic_descriptors(6, 100);
    let options = TrainOptions {
        branching: 5,
        depth: 3,
        ..TrainOptions::default()
    };
    let a = Vocabulary::train(&images, &options).unwrap();
    let b = Vocabulary::train(&images, &options).unwrap();
    let (pa, pb) = (dir.path().join("a.txt"), dir.path().join("b.txt"));
    a.save(&pa).unwrap();
    b.save(&pb).unwrap();
    let ta = std::fs::read_to_string(&pa).unwrap();
    assert_eq!(
        ta,
        std::fs::read_to_string(&pb).unwrap(),
        "training not repeatable"
    );
    assert!(ta.starts_with("5 3 0 0\n"));
    let info = a.info();
    println!("trained: {info:?}");
    assert!(info.words > 25 && info.words <= 125, "{info:?}");
    let back = Vocabulary::load(&pa).unwrap();
    assert_eq!(back.info(), info);
    let pc = dir.path().join("c.txt");
    back.save(&pc).unwrap();
    assert_eq!(
        ta,
        std::fs::read_to_string(&pc).unwrap(),
        "save -> load -> save differs"
    );
    // The loaded tree gives every image the same bag of words as the trained one.
    for d in &images {
        assert_eq!(a.bow(d).unwrap(), back.bow(d).unwrap());
    }
    let e = Vocabulary::train(
        &images,
        &TrainOptions {
            branching: 1,
            ..options
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("branching"), "{e}");
}

/// A `w` x `h` grey image of random rectangles with noise, shifted right by `shift` pixels.
fn rectangles(w: usize, h: usize, seed: u64, shift: usize) -> Vec<u8> {
    let mut rng = Rng(seed);
    let big_w = w + 64;
    let mut img = vec![128u8; big_w * h];
    for _ in 0..500 {
        let (rw, rh) = (4 + rng.below(40), 4 + rng.below(40));
        let (x0, y0) = (rng.below(big_w), rng.below(h));
        let v = rng.below(256) as u8;
        for y in y0..(y0 + rh).min(h) {
            for x in x0..(x0 + rw).min(big_w) {
                img[y * big_w + x] = v;
            }
        }
    }
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        out.extend_from_slice(&img[y * big_w + 32 - shift..y * big_w + 32 - shift + w]);
    }
    out
}

#[test]
fn shipped_vocabulary_scores_self_1_and_a_shifted_view_above_another_scene() {
    let v = Vocabulary::load(&default_vocabulary()).unwrap();
    let info = v.info();
    println!("shipped vocabulary: {info:?}");
    assert!(info.words > 1000, "{info:?}");
    let bow = |img: &[u8]| {
        let f = extract_orb(img, 320, 240, None, &OrbSettings::default()).unwrap();
        v.bow(&f.descriptors).unwrap()
    };
    let a = bow(&rectangles(320, 240, 7, 0));
    let near = bow(&rectangles(320, 240, 7, 12));
    let far = bow(&rectangles(320, 240, 8, 0));
    let (s_self, s_near, s_far) = (v.score(&a, &a), v.score(&a, &near), v.score(&a, &far));
    println!("synthetic: self {s_self:.4}, shifted 12 px {s_near:.4}, other scene {s_far:.4}");
    assert!((s_self - 1.0).abs() < 1e-9);
    assert!(s_near > 1.5 * s_far, "near {s_near} vs far {s_far}");
}

#[test]
#[ignore = "needs real data in ../shared/data or $RDH_DATA_DIR"]
fn seven_scenes_frames_score_their_neighbour_above_a_far_frame() {
    let root = require_shared_data_dir().join("7scenes-50");
    let v = Vocabulary::load(&default_vocabulary()).unwrap();
    let bow = |i: usize| {
        let rgb = read_rgb(&root.join(format!("rgb/{:06}.png", 150 + i))).unwrap();
        let (w, h) = rgb.size();
        let f = extract_orb(&to_gray(&rgb.data), w, h, None, &OrbSettings::default()).unwrap();
        v.bow(&f.descriptors).unwrap()
    };
    let (a, next, far) = (bow(0), bow(1), bow(49));
    let (s_self, s_next, s_far) = (v.score(&a, &a), v.score(&a, &next), v.score(&a, &far));
    println!("7-Scenes: self {s_self:.4}, next frame {s_next:.4}, frame +49 {s_far:.4}");
    assert!((s_self - 1.0).abs() < 1e-9);
    assert!(s_next > s_far, "next {s_next} vs far {s_far}");
}

#[test]
fn cli_reports_a_bad_vocabulary_with_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let bad = write(
        dir.path(),
        "bad.txt",
        &hand_file().replacen(" 0.7\n", " x\n", 1),
    );
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rdhslam"))
        .args(["vocab", "info", bad.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("bad.txt") && stderr.contains("line 5"),
        "{stderr}"
    );
    let good = write(dir.path(), "good.txt", &hand_file());
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rdhslam"))
        .args(["vocab", "info", good.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("4 words"),
        "{stdout}"
    );
}

#[test]
fn keyframe_database_finds_the_place_groups_covisibles_and_forgets_erased_keyframes() {
    let v = Vocabulary::load(&default_vocabulary()).unwrap();
    let bow = |seed: u64, shift: usize| {
        let f = extract_orb(
            &rectangles(320, 240, seed, shift),
            320,
            240,
            None,
            &OrbSettings::default(),
        )
        .unwrap();
        v.bow(&f.descriptors).unwrap()
    };
    // Twelve "keyframes" of different places; keyframe 12 sees place 5 again from 6 px away.
    let mut db = KeyframeDatabase::new();
    for k in 0..12 {
        db.add(k, &bow(200 + k as u64, 0));
    }
    db.add(12, &bow(205, 6));
    assert_eq!(db.len(), 13);
    // A frame looking at place 5 from 12 px.
    let query = bow(205, 12);
    let found = db.query(&query);
    println!("query of place 5: {found:?}");
    assert!(!found.is_empty());
    assert!(
        found[0].keyframe == 5 || found[0].keyframe == 12,
        "best {:?}",
        found[0]
    );
    assert!(found.iter().all(|c| c.keyframe == 5 || c.keyframe == 12));
    // Covisible keyframes pool their scores into one group led by the better of them.
    db.set_covisibles(5, &[12]);
    db.set_covisibles(12, &[5]);
    let grouped = db.query(&query);
    let (s5, s12) = (v.score(&query, &bow(205, 0)), v.score(&query, &bow(205, 6)));
    assert_eq!(grouped.len(), 1, "{grouped:?}");
    assert!(
        (grouped[0].group_score - (s5 + s12)).abs() < 1e-9,
        "{grouped:?}"
    );
    assert_eq!(grouped[0].keyframe, if s12 > s5 { 12 } else { 5 });
    // Culled keyframes leave the index.
    db.erase(5);
    db.erase(12);
    assert_eq!(db.len(), 11);
    let after = db.query(&query);
    assert!(after.iter().all(|c| c.keyframe != 5 && c.keyframe != 12));
    assert!(
        after.iter().all(|c| c.score < 0.5 * found[0].score),
        "{after:?}"
    );
}
