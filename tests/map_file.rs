//! Map files end to end: `rdhslam run --save-map` on a synthetic `static` sequence, then
//! `--load-map` on the same sequence (deterministic mode): tracking must relocalise in the
//! loaded map from the first frame, make no keyframes (localisation only) and give an ATE
//! within 10% of the original run's; with `--keep-mapping` a map of the first quarter grows over
//! the rest. And damaged, foreign, wrong-version and mismatching files are refused with an
//! error naming the file and the problem.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{ate, rdhslam, rendered, run_json, BIN};
use rdhslam::core::Rig;
use rdhslam::pipeline::settings::RunSettings;
use rdhslam::slam::{Pinhole, SlamSettings, SlamSystem, TrainOptions, Vocabulary};
use std::path::Path;
use std::process::Command;

/// Deterministic run without the dense map, plus `extra` arguments.
fn run(seq: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let (s, o) = (seq.to_str().unwrap(), out.to_str().unwrap());
    rdhslam(
        &[
            &["run", s, o, "--deterministic", "--no-map", "-q"][..],
            extra,
        ]
        .concat(),
    );
    run_json(out)
}

fn frames(run: &serde_json::Value) -> Vec<serde_json::Value> {
    run["per_frame"].as_array().unwrap().clone()
}

fn keyframes_made(run: &serde_json::Value) -> usize {
    frames(run)
        .iter()
        .filter(|f| f["slam"]["keyframe"].as_bool().unwrap())
        .count()
}

#[test]
fn saved_map_reloads_and_localises_within_10_percent_of_the_original_ate() {
    const FRAMES: usize = 100;
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("static", FRAMES, &[]);
    let maps = dir.path().join("maps");
    std::fs::create_dir_all(&maps).unwrap();
    let full_map = maps.join("full.rdhmap");

    // The original run, saving its final map.
    let original = dir.path().join("original");
    let a = run(&seq, &original, &["--save-map", full_map.to_str().unwrap()]);
    let (ate_a, n_a) = ate(&seq, &original);
    // Written atomically: the map and nothing else (no temporary left behind).
    let names: Vec<_> = std::fs::read_dir(&maps)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("full.rdhmap")]);

    // Localisation only in the saved map, on the same sequence.
    let localised = dir.path().join("localised");
    let b = run(
        &seq,
        &localised,
        &["--load-map", full_map.to_str().unwrap()],
    );
    let (ate_b, n_b) = ate(&seq, &localised);
    let fb = frames(&b);
    println!(
        "original: ATE {:.2} cm over {n_a} poses, {} keyframes; localised in the saved map: \
         ATE {:.2} cm over {n_b} poses ({:+.1}%), {} keyframes, first frame {}",
        ate_a * 100.0,
        a["keyframes_in_map"],
        ate_b * 100.0,
        (ate_b / ate_a - 1.0) * 100.0,
        b["keyframes_in_map"],
        fb[0]["slam"]["method"]
    );
    assert_eq!(n_a, FRAMES, "the original run tracks every frame");
    assert_eq!(n_b, FRAMES, "every frame is localised in the loaded map");
    assert_eq!(
        fb[0]["slam"]["method"], "Relocalisation",
        "the first frame is found in the loaded map, not made a new map"
    );
    assert_eq!(
        keyframes_made(&b),
        0,
        "localisation only makes no keyframes"
    );
    assert_eq!(b["keyframes_in_map"], a["keyframes_in_map"]);
    assert!(
        a["keyframes_in_map"].as_u64().unwrap() >= 5,
        "too small a map to mean anything"
    );
    assert!(
        ate_b <= 1.1 * ate_a,
        "ATE in the loaded map {ate_b} m, more than 10% above the original {ate_a} m"
    );

    // Keep mapping: a map of the first quarter, loaded and extended over the whole sequence (a
    // map of the first half already holds every keyframe this slow walk needs).
    let part_map = maps.join("part.rdhmap");
    let part = dir.path().join("part");
    let h = run(
        &seq,
        &part,
        &[
            "--max-frames",
            &(FRAMES / 4).to_string(),
            "--save-map",
            part_map.to_str().unwrap(),
        ],
    );
    let extended = dir.path().join("extended");
    let grown_map = maps.join("grown.rdhmap");
    let c = run(
        &seq,
        &extended,
        &[
            "--load-map",
            part_map.to_str().unwrap(),
            "--keep-mapping",
            "--save-map",
            grown_map.to_str().unwrap(),
        ],
    );
    let (ate_c, n_c) = ate(&seq, &extended);
    println!(
        "map of the first quarter: {} keyframes; extended with --keep-mapping: {} keyframes ({} made), \
         ATE {:.2} cm over {n_c} poses",
        h["keyframes_in_map"],
        c["keyframes_in_map"],
        keyframes_made(&c),
        ate_c * 100.0
    );
    assert_eq!(n_c, FRAMES);
    assert_eq!(frames(&c)[0]["slam"]["method"], "Relocalisation");
    assert!(keyframes_made(&c) >= 1, "mapping went on: new keyframes");
    assert!(
        c["keyframes_in_map"].as_u64().unwrap() > h["keyframes_in_map"].as_u64().unwrap(),
        "the map grew"
    );
    assert!(ate_c <= 0.015, "ATE with the extended map {ate_c} m");
    // The grown map loads again.
    let again = dir.path().join("again");
    let d = run(&seq, &again, &["--load-map", grown_map.to_str().unwrap()]);
    assert_eq!(d["keyframes_in_map"], c["keyframes_in_map"]);
    assert_eq!(ate(&seq, &again).1, FRAMES);

    // Localisation only cannot build a dense map: refused up front with the fix.
    let out = Command::new(BIN)
        .args(["run", seq.to_str().unwrap()])
        .arg(dir.path().join("dense"))
        .args(["--load-map", full_map.to_str().unwrap(), "-q"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("--no-map"), "{stderr}");
}

/// FNV-1a 64, the map file's checksum (to forge a file whose damage only the parser sees).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Rewrite the checksum after editing the payload.
fn reseal(bytes: &mut [u8]) {
    let n = bytes.len();
    let sum = fnv1a(&bytes[20..n - 8]);
    bytes[n - 8..].copy_from_slice(&sum.to_le_bytes());
}

/// Header (20 bytes), camera (64), pyramid (12), vocabulary (16), next ids (16): the keyframe
/// count's offset (see cpp/include/rdh/map/map_io.h).
const KEYFRAME_COUNT_OFFSET: usize = 20 + 64 + 12 + 16 + 16;

struct Loader {
    settings: SlamSettings,
    vocabulary: Vocabulary,
}

impl Loader {
    /// Load `bytes` (written to `path`) into a fresh system as the pipeline would set it up.
    fn load(&self, path: &Path, bytes: &[u8]) -> Result<(), String> {
        std::fs::write(path, bytes).unwrap();
        self.load_with(path, &self.settings, &self.vocabulary)
    }

    fn load_with(
        &self,
        path: &Path,
        settings: &SlamSettings,
        vocabulary: &Vocabulary,
    ) -> Result<(), String> {
        let mut slam = SlamSystem::new(settings).unwrap();
        slam.set_vocabulary(vocabulary).unwrap();
        slam.load_map(path, false).map_err(|e| e.to_string())
    }

    /// The load must fail with a message naming the file and containing `what`.
    fn refuses(&self, path: &Path, bytes: &[u8], what: &str, case: &str) {
        let err = self
            .load(path, bytes)
            .expect_err(&format!("{case}: a bad file loaded"));
        println!("{case}: {err}");
        assert!(
            err.contains(&path.display().to_string()) && err.contains(what),
            "{case}: expected an error naming {} and saying `{what}`, got: {err}",
            path.display()
        );
    }
}

#[test]
fn damaged_foreign_or_mismatching_map_files_are_refused_with_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("static", 12, &[]);
    let map = dir.path().join("map.rdhmap");
    run(
        &seq,
        &dir.path().join("run"),
        &["--save-map", map.to_str().unwrap()],
    );
    let good = std::fs::read(&map).unwrap();
    let rig = Rig::read(&seq.join("calibration.yaml")).unwrap();
    let camera = Pinhole {
        fx: rig.depth.fx,
        fy: rig.depth.fy,
        cx: rig.depth.cx,
        cy: rig.depth.cy,
    };
    let run_settings = RunSettings::default();
    let loader = Loader {
        settings: run_settings.slam_settings(camera, rig.depth.width, rig.depth.height, true),
        vocabulary: Vocabulary::load(&run_settings.vocabulary).unwrap(),
    };
    let bad = dir.path().join("bad.rdhmap");
    // The control: the file as saved loads.
    loader.load(&bad, &good).unwrap();
    println!("map file of {} bytes", good.len());

    // Truncated anywhere: inside the magic, the header, the payload, the checksum.
    let n = good.len();
    for cut in [
        0,
        3,
        8,
        11,
        19,
        20,
        64,
        KEYFRAME_COUNT_OFFSET + 4,
        n / 3,
        n / 2,
        n - 9,
        n - 1,
    ] {
        loader.refuses(&bad, &good[..cut], "truncated", &format!("cut at {cut}"));
    }
    // Foreign files: another format's bytes, a text file.
    let mut zip = good.clone();
    zip[..4].copy_from_slice(b"PK\x03\x04");
    loader.refuses(&bad, &zip, "not an rdhslam map file", "wrong magic");
    let text = std::fs::read(seq.join("calibration.yaml")).unwrap();
    loader.refuses(&bad, &text, "not an rdhslam map file", "a YAML file");
    // Another format version: the previous one (without the keyframes' map ids) and a future
    // one.
    for version in [2u32, 4] {
        let mut other = good.clone();
        other[8..12].copy_from_slice(&version.to_le_bytes());
        let expected = format!("format version {version}");
        loader.refuses(&bad, &other, &expected, &expected);
    }
    // A flipped payload byte.
    let mut flipped = good.clone();
    flipped[n / 2] ^= 0x5a;
    loader.refuses(&bad, &flipped, "checksum mismatch", "flipped byte");
    // Trailing bytes.
    let mut longer = good.clone();
    longer.extend_from_slice(&[0; 5]);
    loader.refuses(&bad, &longer, "unexpected bytes", "trailing bytes");
    // Corrupt counts behind a valid checksum: absurd, and one too many.
    let count = u64::from_le_bytes(
        good[KEYFRAME_COUNT_OFFSET..KEYFRAME_COUNT_OFFSET + 8]
            .try_into()
            .unwrap(),
    );
    assert!(
        (1..1000).contains(&count),
        "keyframe count {count} not where expected"
    );
    let mut huge = good.clone();
    huge[KEYFRAME_COUNT_OFFSET..KEYFRAME_COUNT_OFFSET + 8].copy_from_slice(&u64::MAX.to_le_bytes());
    reseal(&mut huge);
    loader.refuses(&bad, &huge, "corrupt count", "count u64::MAX");
    let mut plus_one = good.clone();
    plus_one[KEYFRAME_COUNT_OFFSET..KEYFRAME_COUNT_OFFSET + 8]
        .copy_from_slice(&(count + 1).to_le_bytes());
    reseal(&mut plus_one);
    // The reader then takes the point section for a keyframe; which check stops it depends on
    // the bytes it meets, so only the file name is required of the message.
    loader.refuses(&bad, &plus_one, "", "count + 1");
    // A keyframe id beyond the file's own next id.
    let mut bad_id = good.clone();
    let first_id = KEYFRAME_COUNT_OFFSET + 8;
    bad_id[first_id..first_id + 8].copy_from_slice(&(1i64 << 40).to_le_bytes());
    reseal(&mut bad_id);
    loader.refuses(&bad, &bad_id, "out of order or out of range", "keyframe id");

    // The right file for another camera or vocabulary.
    std::fs::write(&bad, &good).unwrap();
    let mut other_camera = loader.settings;
    other_camera.camera.fx *= 1.01;
    let err = loader
        .load_with(&bad, &other_camera, &loader.vocabulary)
        .unwrap_err();
    assert!(
        err.contains("another camera") && err.contains("bad.rdhmap"),
        "{err}"
    );
    let descriptors: Vec<u8> = (0..64 * 32).map(|i| (i * 37 % 251) as u8).collect();
    let tiny = Vocabulary::train(
        &[descriptors],
        &TrainOptions {
            branching: 4,
            depth: 2,
            ..TrainOptions::default()
        },
    )
    .unwrap();
    let err = loader.load_with(&bad, &loader.settings, &tiny).unwrap_err();
    assert!(
        err.contains("vocabulary") && err.contains("bad.rdhmap"),
        "{err}"
    );

    // Only before the first frame.
    let mut slam = SlamSystem::new(&loader.settings).unwrap();
    slam.set_vocabulary(&loader.vocabulary).unwrap();
    let pixels = rig.depth.width * rig.depth.height;
    slam.track(&vec![0; pixels], &vec![0.0; pixels], None, 0.0)
        .unwrap();
    let err = slam.load_map(&bad, false).unwrap_err().to_string();
    assert!(err.contains("before the first frame"), "{err}");
}
