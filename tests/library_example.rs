//! The library example `examples/track_folder.rs` (frames prepared and tracked through the
//! public API) against the CLI on the same folder: the same trajectory, byte for byte.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{rdhslam, rendered};
use std::path::PathBuf;
use std::process::Command;

/// An example binary as `cargo test` builds it (beside the test binaries' `deps/` folder).
fn example_binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let profile_dir = exe.parent().and_then(|deps| deps.parent()).unwrap();
    let path = profile_dir.join("examples").join(name);
    assert!(
        path.is_file(),
        "{} not built (cargo test builds the examples)",
        path.display()
    );
    path
}

#[test]
fn the_library_example_tracks_like_the_cli() {
    let dir = tempfile::tempdir().unwrap();
    // Walkers on the paper rig: the thermal mask and the geometric check are on the path.
    let seq = rendered("walking_xyz", 100, &["--rig", "paper"]);
    let seq_arg = seq.to_str().unwrap();
    let out = dir.path().join("run");
    rdhslam(&[
        "-q",
        "run",
        seq_arg,
        out.to_str().unwrap(),
        "--deterministic",
        "--no-map",
    ]);
    let trajectory = dir.path().join("example.txt");
    let result = Command::new(example_binary("track_folder"))
        .args([seq_arg, trajectory.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "track_folder failed: {}",
        String::from_utf8_lossy(&result.stderr)
    );
    let printed = String::from_utf8_lossy(&result.stdout);
    println!("{printed}");
    assert!(printed.contains("keyframe"), "{printed}");
    let cli = std::fs::read_to_string(out.join("CameraTrajectory.txt")).unwrap();
    let example = std::fs::read_to_string(&trajectory).unwrap();
    let poses = cli.lines().filter(|l| !l.starts_with('#')).count();
    assert_eq!(poses, 100, "every frame tracked");
    assert_eq!(
        cli, example,
        "the example's trajectory differs from the CLI's"
    );
}
