//! `rdhslam run --rerun FILE.rrd`: the recording is read back with the Rerun SDK of the same
//! version (PyPI `rerun-sdk`, in the venv `scripts/setup` makes) through
//! `scripts/rrd_counts.py`, and what it holds per frame is checked against run.json.
#![cfg(feature = "rerun")]
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{rdhslam, rendered, run_json, synth};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

const FRAMES: usize = 20;

/// The Python with `rerun-sdk`: `$RDH_RERUN_PYTHON`, or the venv `scripts/setup` makes.
fn python() -> PathBuf {
    common::setup_venv_python("viewerenv", "RDH_RERUN_PYTHON", "rerun-sdk")
}

/// The per-entity, per-component, per-frame value counts of an .rrd, as the SDK reads it.
fn counts(rrd: &Path) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/rrd_counts.py");
    let out = Command::new(python())
        .arg(script)
        .arg(rrd)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "rrd_counts.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Frames (as the counts key them) at which `component` of `entity` was logged, with counts.
fn per_frame(counts: &Value, entity: &str, component: &str) -> Vec<(usize, u64)> {
    let Some(map) = counts["entities"][entity][component].as_object() else {
        return Vec::new();
    };
    let mut v: Vec<(usize, u64)> = map
        .iter()
        .filter(|(k, _)| k.as_str() != "static")
        .map(|(k, n)| (k.parse().unwrap(), n.as_u64().unwrap()))
        .collect();
    v.sort_unstable();
    v
}

fn static_count(counts: &Value, entity: &str, component: &str) -> u64 {
    counts["entities"][entity][component]["static"]
        .as_u64()
        .unwrap_or(0)
}

#[test]
fn recording_holds_what_run_json_reports() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("walking_xyz", FRAMES, &[]);
    let out = dir.path().join("out");
    let rrd = out.join("run.rrd");
    rdhslam(&[
        "run",
        seq.to_str().unwrap(),
        out.to_str().unwrap(),
        "--deterministic",
        "--feature-strip",
        "0",
        "--rerun",
        rrd.to_str().unwrap(),
        "-q",
    ]);
    let report = run_json(&out);
    let frames = report["per_frame"].as_array().unwrap();
    assert_eq!(frames.len(), FRAMES);
    let c = counts(&rrd);
    assert_eq!(c["recordings"], 1, "{c}");
    assert_eq!(c["blueprints"], 1, "the layout travels with the file");

    let image = "/world/camera/image";
    let all: Vec<(usize, u64)> = (0..FRAMES).map(|i| (i, 1)).collect();
    for layer in ["colour", "thermal"] {
        let e = format!("{image}/{layer}");
        assert_eq!(per_frame(&c, &e, "EncodedImage:blob"), all, "{e}");
    }
    assert_eq!(
        per_frame(&c, &format!("{image}/depth"), "EncodedDepthImage:blob"),
        all
    );
    assert_eq!(
        per_frame(&c, &format!("{image}/mask"), "SegmentationImage:buffer"),
        all,
        "one person mask per frame"
    );
    assert_eq!(
        static_count(&c, &format!("{image}/mask"), "AnnotationContext:context"),
        1,
        "the mask's classes, once"
    );
    assert_eq!(static_count(&c, image, "Pinhole:image_from_camera"), 1);

    // A pose for each tracked frame, keypoints as the tracker counted them.
    let tracked: Vec<(usize, u64)> = frames
        .iter()
        .enumerate()
        .filter(|(_, f)| f["slam"]["state"] == "Ok")
        .map(|(i, _)| (i, 1))
        .collect();
    assert!(tracked.len() >= FRAMES - 1, "{} tracked", tracked.len());
    assert_eq!(
        per_frame(&c, "/world/camera", "Transform3D:translation"),
        tracked
    );
    let keypoints = |group: &str| {
        per_frame(
            &c,
            &format!("{image}/keypoints/{group}"),
            "Points2D:positions",
        )
    };
    let (inliers, outliers, unmatched) = (
        keypoints("inliers"),
        keypoints("outliers"),
        keypoints("unmatched"),
    );
    for (i, f) in frames.iter().enumerate() {
        let logged: u64 = [&inliers, &outliers, &unmatched]
            .iter()
            .map(|g| g.iter().find(|(k, _)| *k == i).map_or(0, |(_, n)| *n))
            .sum();
        assert_eq!(
            logged,
            f["slam"]["n_features"].as_u64().unwrap(),
            "frame {i}: keypoints logged vs n_features"
        );
    }
    assert!(
        inliers.iter().map(|(_, n)| n).sum::<u64>() > 100 * FRAMES as u64 / 2,
        "most keypoints are tracked: {inliers:?}"
    );

    // The map at each keyframe; the end of the run.
    let keyframes: Vec<usize> = frames
        .iter()
        .enumerate()
        .filter(|(_, f)| f["slam"]["keyframe"] == true)
        .map(|(i, _)| i)
        .collect();
    let map_at: Vec<usize> = per_frame(&c, "/world/map_points", "Points3D:positions")
        .iter()
        .map(|(i, _)| *i)
        .collect();
    assert_eq!(map_at, keyframes);
    let last_keyframe = *keyframes.last().unwrap();
    assert_eq!(
        per_frame(&c, "/world/map_points", "Points3D:positions").last(),
        Some(&(
            last_keyframe,
            frames[last_keyframe]["slam"]["n_map_points"]
                .as_u64()
                .unwrap()
        )),
        "the map points the last keyframe left"
    );
    let strip = |e: &str| static_count(&c, e, "LineStrips3D:strips");
    assert_eq!(strip("/world/trajectory/estimate"), 1);
    assert_eq!(strip("/world/trajectory/ground_truth"), 1);
    assert_eq!(
        static_count(&c, "/world/dense_map", "Points3D:positions"),
        report["dense"]["stats"]["points_map"].as_u64().unwrap(),
        "the dense cloud as map.ply has it"
    );
    assert_eq!(per_frame(&c, "/tracking/log", "TextLog:text"), all);
}

#[test]
fn a_run_that_tracks_nothing_still_leaves_a_whole_recording() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    synth(&seq, "static", 3, &[]);
    // Not one depth pixel: nothing can be tracked and the run fails, but what the frames
    // looked like is what a user needs to see then.
    for e in std::fs::read_dir(seq.join("depth")).unwrap() {
        let path = e.unwrap().path();
        let mut depth = rdhslam::core::sequence::read_depth_png(&path).unwrap();
        depth.data.fill(0);
        rdhslam::core::sequence::write_depth_png(&path, &depth).unwrap();
    }
    let out = dir.path().join("out");
    let rrd = dir.path().join("run.rrd");
    let o = Command::new(common::BIN)
        .args([
            "run",
            seq.to_str().unwrap(),
            out.to_str().unwrap(),
            "--no-map",
            "--rerun",
            rrd.to_str().unwrap(),
            "-q",
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let c = counts(&rrd);
    let three: Vec<(usize, u64)> = (0..3).map(|i| (i, 1)).collect();
    assert_eq!(
        per_frame(&c, "/world/camera/image/colour", "EncodedImage:blob"),
        three
    );
    assert!(per_frame(&c, "/world/camera", "Transform3D:translation").is_empty());
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        names
            .iter()
            .all(|n| n == "run.rrd" || !n.contains("run.rrd")),
        "temporary files left: {names:?}"
    );
}

/// A process that is killed when the test ends, however it ends.
struct Server(std::process::Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The viewer's executable, from the same venv as the SDK. The binary itself, not the venv's
/// `rerun` launcher: that is a Python script which, started with SIGINT ignored (as a job
/// started in the background is), ignores it too, and which leaves the binary running when it is
/// killed.
fn rerun_binary() -> PathBuf {
    let o = Command::new(python())
        .args([
            "-c",
            "import os, rerun_cli; print(os.path.join(os.path.dirname(rerun_cli.__file__), 'rerun'))",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    PathBuf::from(String::from_utf8(o.stdout).unwrap().trim())
}

/// Wait until `path` has kept its size for a second (at most 60 s).
fn wait_until_settled(path: &Path) {
    let mut last = None;
    let mut same = 0;
    for _ in 0..600 {
        let size = std::fs::metadata(path).map(|m| m.len()).ok();
        same = if size.is_some() && size == last {
            same + 1
        } else {
            0
        };
        if same >= 10 {
            return;
        }
        last = size;
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    panic!("{} never settled (size {last:?})", path.display());
}

#[test]
fn streaming_to_a_viewer_delivers_the_frames() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("walking_xyz", FRAMES, &[]);
    // A free port for the receiving end: Rerun's own server, saving what it receives.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let saved = dir.path().join("received.rrd");
    let server = Server(
        Command::new(rerun_binary())
            .args(["--port", &port.to_string(), "--save"])
            .arg(&saved)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    );
    let listening = (0..300).any(|_| {
        std::thread::sleep(std::time::Duration::from_millis(100));
        std::net::TcpStream::connect(("127.0.0.1", port)).is_ok()
    });
    assert!(listening, "the Rerun server never listened on {port}");
    let out = dir.path().join("out");
    let address = format!("rerun+http://127.0.0.1:{port}/proxy");
    rdhslam(&[
        "run",
        seq.to_str().unwrap(),
        out.to_str().unwrap(),
        "--deterministic",
        "--no-map",
        "--feature-strip",
        "0",
        "--rerun-connect",
        &address,
        "-q",
    ]);
    // The server writes what it receives as it comes: once the file stops growing, stopping the
    // server (as the guard does) loses nothing.
    wait_until_settled(&saved);
    drop(server);
    let c = counts(&saved);
    let report = run_json(&out);
    let ok = report["per_frame"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["slam"]["state"] == "Ok")
        .count();
    assert_eq!(
        per_frame(&c, "/world/camera", "Transform3D:translation").len(),
        ok
    );
    assert_eq!(
        per_frame(&c, "/world/camera/image/colour", "EncodedImage:blob").len(),
        FRAMES
    );
    assert_eq!(
        static_count(&c, "/world/trajectory/estimate", "LineStrips3D:strips"),
        1,
        "the end of the run arrives too"
    );
}

#[test]
fn streaming_without_a_viewer_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("walking_xyz", 2, &[]);
    // A port nothing listens on: bound, then released.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let address = format!("rerun+http://127.0.0.1:{port}/proxy");
    for (to, says) in [
        (address.as_str(), "no Rerun viewer listens at"),
        ("http://127.0.0.1:9876", "is not a Rerun viewer address"),
    ] {
        let o = Command::new(common::BIN)
            .args(["run", seq.to_str().unwrap()])
            .arg(dir.path().join("out"))
            .args(["--no-map", "--rerun-connect", to, "-q"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success());
        assert!(
            stderr.contains(says) && stderr.contains(to),
            "{to}: {stderr}"
        );
    }
}
