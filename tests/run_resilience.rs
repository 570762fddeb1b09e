//! A run that meets trouble keeps what it did: SIGINT and SIGTERM mid-run, truncated and
//! missing images, depth that never lets tracking start; and it says so. Each runs the real
//! CLI on a rendered sequence, as a user would, with stderr going to a pipe (no terminal), so
//! the plain progress lines are what the test reads to know how far a run has come.
#![allow(clippy::unwrap_used)]

mod common;

use common::{ate, rendered, run_json, synth, BIN};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

/// The sequence's length (shared with the pipeline tests' static preset, so it is rendered
/// once).
const RENDERED: usize = 100;
/// Frames the runs use (`--max-frames`).
const FRAMES: usize = 60;

/// The rendered static sequence and its clean deterministic run, made once per test binary
/// (under the target folder: a static is never dropped, so a temporary folder would stay).
fn clean() -> &'static (PathBuf, PathBuf) {
    static CLEAN: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    CLEAN.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("run_resilience");
        let _ = std::fs::remove_dir_all(&dir);
        let seq = rendered("static", RENDERED, &[]);
        let out = dir.join("clean");
        first_frames(&seq, &out, FRAMES);
        (seq, out)
    })
}

/// Poses of a TUM file, one line each.
fn poses(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect()
}

/// Start `rdhslam ARGS`; once its progress lines report `after` frames done, send `signal`
/// `times` times; return the exit code and stderr.
fn interrupt(args: &[&str], after: usize, signal: &str, times: usize) -> (Option<i32>, String) {
    interrupt_work(args, "tracking", after, signal, times)
}

/// [`interrupt`] for the progress lines of the work called `what`.
fn interrupt_work(
    args: &[&str],
    what: &str,
    after: usize,
    signal: &str,
    times: usize,
) -> (Option<i32>, String) {
    let prefix = format!("rdhslam: {what}: ");
    let mut child = Command::new(BIN)
        .args(args)
        .args(["--progress-interval", "0.1"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id().to_string();
    let mut stderr = String::new();
    let kill = || {
        // The shell's own kill: a minimal system may have no kill program.
        let status = Command::new("sh")
            .args(["-c", &format!("kill -{signal} {pid}")])
            .status()
            .unwrap();
        assert!(status.success());
    };
    let mut sent = 0;
    for line in BufReader::new(child.stderr.take().unwrap()).lines() {
        let line = line.unwrap();
        stderr += &line;
        stderr.push('\n');
        let done = line
            .strip_prefix(prefix.as_str())
            .and_then(|rest| rest.split('/').next())
            .and_then(|n| n.parse::<usize>().ok());
        // Each further signal waits for the run to acknowledge the one before, so two are
        // never merged into one delivery; the acknowledgement comes long before a run stopping
        // after its frames in flight reaches its final steps.
        let acknowledged = line.contains(&format!("rdhslam: SIG{signal}"));
        let due = (sent == 0 && done.is_some_and(|n| n >= after)) || (sent > 0 && acknowledged);
        if due && sent < times {
            kill();
            sent += 1;
        }
    }
    assert!(sent > 0, "the run ended before {after} frames: {stderr}");
    assert_eq!(
        sent, times,
        "the run ended before it took every signal: {stderr}"
    );
    (child.wait().unwrap().code(), stderr)
}

/// Run `rdhslam run SEQ OUT --deterministic --no-map --max-frames N` (one core).
fn first_frames(seq: &Path, out: &Path, frames: usize) {
    common::rdhslam(&[
        "run",
        seq.to_str().unwrap(),
        out.to_str().unwrap(),
        "--deterministic",
        "--no-map",
        "--max-frames",
        &frames.to_string(),
        "-q",
    ]);
}

/// The trajectories of `a` are those of `b`, byte for byte.
fn assert_same_trajectories(a: &Path, b: &Path) {
    for file in ["CameraTrajectory.txt", "KeyFrameTrajectory.txt"] {
        let (ta, tb) = (
            std::fs::read_to_string(a.join(file)).unwrap(),
            std::fs::read_to_string(b.join(file)).unwrap(),
        );
        assert!(
            ta == tb,
            "{file} of {} and {} differ",
            a.display(),
            b.display()
        );
    }
}

#[test]
fn sigint_and_sigterm_mid_run_write_the_frames_done() {
    let (seq, _) = clean();
    let dir = tempfile::tempdir().unwrap();
    let (int_out, term_out) = (dir.path().join("int"), dir.path().join("term"));
    let map_file = dir.path().join("term.map");
    let (seq_arg, frames) = (seq.to_str().unwrap(), FRAMES.to_string());
    let common_args = ["--deterministic", "--max-frames", &frames];
    let int_args = [
        &["run", seq_arg, int_out.to_str().unwrap()][..],
        &common_args,
    ]
    .concat();
    let term_args = [
        &["run", seq_arg, term_out.to_str().unwrap()][..],
        &common_args,
        &["--save-map", map_file.to_str().unwrap()],
    ]
    .concat();
    // One SIGINT: an orderly stop with the dense map; two SIGTERMs: the dense map and the map
    // file are skipped.
    let (int, term) = std::thread::scope(|s| {
        let int = s.spawn(|| interrupt(&int_args, 20, "INT", 1));
        let term = s.spawn(|| interrupt(&term_args, 20, "TERM", 2));
        (int.join().unwrap(), term.join().unwrap())
    });
    let mut done_by = Vec::new();
    for ((code, stderr), out, want_code, signal) in
        [(int, &int_out, 130, 2), (term, &term_out, 143, 15)]
    {
        assert_eq!(code, Some(want_code), "{stderr}");
        assert!(stderr.contains("interrupted by SIG"), "{stderr}");
        let j = run_json(out);
        assert_eq!(j["interrupted"], true);
        assert_eq!(j["end"]["signal"], signal);
        let done = j["frames_done"].as_u64().unwrap() as usize;
        assert!((20..FRAMES).contains(&done), "{done} frames done");
        assert_eq!(
            poses(&out.join("CameraTrajectory.txt")).len(),
            done,
            "every frame done is tracked on this preset"
        );
        done_by.push((out, done));
    }
    // An interrupted deterministic run writes what a run of the frames it did writes.
    std::thread::scope(|s| {
        for &(out, done) in &done_by {
            s.spawn(move || {
                let reference = out.with_extension("first");
                first_frames(seq, &reference, done);
                assert_same_trajectories(out, &reference);
                println!(
                    "{}: {done} frames, the same as a run of them",
                    out.display()
                );
            });
        }
    });
    let term_json = run_json(&term_out);
    assert_eq!(term_json["end"]["final_steps_skipped"], true);
    assert!(!map_file.exists(), "a second signal skips the map file");
    assert!(!term_out.join("map.ply").exists());
    assert_eq!(run_json(&int_out)["end"]["final_steps_skipped"], false);
    assert!(int_out.join("map.ply").is_file() && int_out.join("map.bt").is_file());
}

/// The path of line `n` (0-based) of one of a sequence's lists.
fn listed_file(seq: &Path, list: &str, n: usize) -> PathBuf {
    let text = std::fs::read_to_string(seq.join(list)).unwrap();
    let line = text.lines().filter(|l| !l.starts_with('#')).nth(n).unwrap();
    seq.join(line.split_whitespace().nth(1).unwrap())
}

#[test]
fn a_truncated_depth_image_and_a_missing_colour_image_are_skipped_or_stop_the_run() {
    let (clean_seq, clean) = clean();
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("damaged");
    synth(&seq, "static", RENDERED, &[]);
    let depth = listed_file(&seq, "depth.txt", 40);
    let bytes = std::fs::read(&depth).unwrap();
    std::fs::write(&depth, &bytes[..bytes.len() / 3]).unwrap();
    let colour = listed_file(&seq, "rgb.txt", 15);
    std::fs::remove_file(&colour).unwrap();
    let (skip, stop) = (dir.path().join("skip"), dir.path().join("stop"));
    let first = dir.path().join("first15");
    let run = |out: &Path, policy: &str| {
        Command::new(BIN)
            .args(["run", seq.to_str().unwrap(), out.to_str().unwrap()])
            .args(["--deterministic", "--no-map", "--on-bad-frame", policy])
            .args(["--max-frames", &FRAMES.to_string()])
            .output()
            .unwrap()
    };
    let (skipped, stopped) = std::thread::scope(|s| {
        let a = s.spawn(|| run(&skip, "skip"));
        let b = s.spawn(|| {
            let stopped = run(&stop, "stop");
            first_frames(clean_seq, &first, 15);
            stopped
        });
        (a.join().unwrap(), b.join().unwrap())
    });
    let skip_err = String::from_utf8_lossy(&skipped.stderr);
    assert!(skipped.status.success(), "{skip_err}");
    for (frame, file) in [(15, &colour), (40, &depth)] {
        let warning = format!("frame {frame} skipped: {}", file.display());
        assert!(skip_err.contains(&warning), "no `{warning}` in {skip_err}");
    }
    let j = run_json(&skip);
    let indices: Vec<u64> = j["skipped_frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["index"].as_u64().unwrap())
        .collect();
    assert_eq!(indices, [15, 40]);
    assert_eq!(j["frames_done"], FRAMES);
    let (clean_ate, _) = ate(clean_seq, clean);
    let (skip_ate, n) = ate(&seq, &skip);
    println!(
        "skip: {n} poses, ATE {:.2} cm (clean run {:.2} cm)",
        skip_ate * 100.0,
        clean_ate * 100.0
    );
    assert_eq!(n, FRAMES - 2);
    assert!(skip_ate <= 1.1 * clean_ate, "{skip_ate} m vs {clean_ate} m");

    // `stop` ends at frame 15 and writes what a run of frames 0-14 writes.
    let stop_err = String::from_utf8_lossy(&stopped.stderr);
    assert_eq!(stopped.status.code(), Some(1), "{stop_err}");
    assert!(
        stop_err.contains(&format!("frame 15: {}", colour.display())),
        "{stop_err}"
    );
    assert_eq!(poses(&stop.join("CameraTrajectory.txt")).len(), 15);
    assert_same_trajectories(&stop, &first);
    assert_eq!(run_json(&stop)["end"]["kind"], "bad_frame");
}

/// Overwrite the depth images of frames `from..` of the first `frames` with zeros.
fn zero_depth(seq: &Path, from: usize, frames: usize) {
    for n in from..frames {
        let path = listed_file(seq, "depth.txt", n);
        let image = image::open(&path).unwrap();
        let zeros = image::ImageBuffer::<image::Luma<u16>, _>::new(image.width(), image.height());
        zeros.save(&path).unwrap();
    }
}

#[test]
fn a_run_without_usable_depth_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let (never, late) = (dir.path().join("never"), dir.path().join("late"));
    synth(&never, "static", RENDERED, &[]);
    synth(&late, "static", RENDERED, &[]);
    zero_depth(&never, 0, 20);
    zero_depth(&late, 10, 30);
    let run = |seq: &Path, frames: &str| {
        let out = seq.with_extension("out");
        Command::new(BIN)
            .args(["run", seq.to_str().unwrap(), out.to_str().unwrap()])
            .args(["--deterministic", "--no-map", "--max-frames", frames])
            .output()
            .unwrap()
    };
    let (never_run, late_run) = std::thread::scope(|s| {
        let a = s.spawn(|| run(&never, "20"));
        let b = s.spawn(|| run(&late, "30"));
        (a.join().unwrap(), b.join().unwrap())
    });
    // Never initialised: a failed run, and the reason with the numbers.
    let err = String::from_utf8_lossy(&never_run.stderr);
    assert_eq!(never_run.status.code(), Some(1), "{err}");
    for words in [
        "no frame was tracked",
        "never initialised",
        "had 0 keypoints with depth, 500 needed",
    ] {
        assert!(err.contains(words), "no `{words}` in {err}");
    }
    // Lost after frame 10: the run succeeds and says for how many frames it was lost.
    let err = String::from_utf8_lossy(&late_run.stderr);
    assert!(late_run.status.success(), "{err}");
    assert!(
        err.contains("tracking was lost for 20 of 30 frames (between frame 10 and 29)"),
        "{err}"
    );
    assert_eq!(
        poses(&late.with_extension("out").join("CameraTrajectory.txt")).len(),
        10
    );
}

#[test]
fn an_interrupted_render_is_a_whole_shorter_sequence() {
    let (full, _) = clean();
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("short");
    let args = [
        "synth",
        seq.to_str().unwrap(),
        "--preset",
        "static",
        "--frames",
    ];
    let (code, stderr) = interrupt_work(
        &[&args[..], &[&RENDERED.to_string()]].concat(),
        "static",
        4,
        "INT",
        1,
    );
    assert_eq!(code, Some(130), "{stderr}");
    let listed = |s: &Path| -> Vec<String> {
        std::fs::read_to_string(s.join("depth.txt"))
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(str::to_owned)
            .collect()
    };
    let (kept, all) = (listed(&seq), listed(full));
    println!("render stopped with {} of {RENDERED} frames", kept.len());
    assert!((4..RENDERED).contains(&kept.len()), "{} frames", kept.len());
    assert_eq!(kept[..], all[..kept.len()]);
    assert_eq!(poses(&seq.join("groundtruth.txt")).len(), kept.len());
    assert_eq!(
        std::fs::read_dir(seq.join("depth")).unwrap().count(),
        kept.len(),
        "only the listed frames' images stay"
    );
    // The frames kept are those of an uninterrupted render.
    for n in [0, kept.len() - 1] {
        assert!(
            std::fs::read(listed_file(&seq, "depth.txt", n)).unwrap()
                == std::fs::read(listed_file(full, "depth.txt", n)).unwrap(),
            "depth image {n} differs from the uninterrupted render"
        );
    }
    let synth_json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(seq.join("synth.json")).unwrap()).unwrap();
    assert_eq!(synth_json["interrupted"], true);
    assert_eq!(synth_json["summary"]["frames"], kept.len());
}
