//! Helpers shared by the integration tests.

// Each test binary compiles this module and uses only part of it; a failed unwrap is a failed
// test, also in the binaries that do not allow unwrap crate-wide.
#![allow(dead_code, clippy::unwrap_used)]

pub mod recut;

/// SplitMix64: a tiny deterministic generator for synthetic test data.
pub struct Rng(pub u64);

impl Rng {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n`.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// Uniform in the open interval `(lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let unit = ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        lo + (hi - lo) * unit
    }

    /// Standard normal (Box–Muller).
    pub fn gaussian(&mut self) -> f64 {
        let r = (-2.0 * self.uniform(0.0, 1.0).ln()).sqrt();
        r * (std::f64::consts::TAU * self.uniform(0.0, 1.0)).cos()
    }
}

/// The grey image of an RGB buffer (ITU-R BT.601 luma, rounded).
pub fn to_gray(rgb: &[u8]) -> Vec<u8> {
    rgb.chunks_exact(3)
        .map(|p| ((299 * p[0] as u32 + 587 * p[1] as u32 + 114 * p[2] as u32 + 500) / 1000) as u8)
        .collect()
}

// --- The CLI end to end: shared by the tests that run `rdhslam` as a user would ---

/// The CLI under test, as Cargo built it for the integration tests.
pub const BIN: &str = env!("CARGO_BIN_EXE_rdhslam");

/// Run the CLI; a failure fails the test with the CLI's own error.
pub fn rdhslam(args: &[&str]) -> std::process::Output {
    let out = std::process::Command::new(BIN).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "rdhslam {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Run several CLI invocations at once (deterministic runs are single-threaded: two of them
/// use two cores); any failure fails the test with that run's error.
pub fn rdhslam_concurrently(runs: &[&[&str]]) {
    let children: Vec<_> = runs
        .iter()
        .map(|args| {
            let child = std::process::Command::new(BIN)
                .args(*args)
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            (args, child)
        })
        .collect();
    for (args, child) in children {
        let out = child.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "rdhslam {args:?} failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// The rendered sequence of `frames` frames of a synthetic preset (`rdhslam synth`), plus
/// `extra` arguments (a rig, a frame rate), shared by every test that asks for the same render:
/// read it, never write into it (damage a copy from `synth`).
///
/// Rendering is most of an end-to-end test's CPU time, and several tests render the same
/// sequence: a render is kept under the target folder, keyed by its arguments and by the CLI
/// binary (a rebuilt binary renders afresh). Sharing it, rather than copying it per test, keeps
/// the disk a test run needs near the size of the renders (full-size colour is ~3.5 MB a frame).
pub fn rendered(preset: &str, frames: usize, extra: &[&str]) -> std::path::PathBuf {
    let n = frames.to_string();
    let args: Vec<&str> = [&["--preset", preset, "--frames", &n][..], extra].concat();
    synth_cache(&args)
}

/// A render of `preset` like `rendered`'s, made in `dir` (the test's temporary folder) and gone
/// with it, for a sequence that only one test reads: the cache keeps every render until the test
/// run ends, and a 600-frame loop is 1.4 GB.
pub fn rendered_for_one_test(
    dir: &std::path::Path,
    preset: &str,
    frames: usize,
    extra: &[&str],
) -> std::path::PathBuf {
    let n = frames.to_string();
    let seq = dir.join("sequence");
    let out = seq.to_str().unwrap();
    rdhslam(
        &[
            &["synth", out, "--preset", preset, "--frames", &n][..],
            extra,
            &["-q"],
        ]
        .concat(),
    );
    seq
}

/// A copy of the render of `rendered(preset, frames, extra)` in `dir`, for a test that damages
/// its sequence on purpose.
pub fn synth(dir: &std::path::Path, preset: &str, frames: usize, extra: &[&str]) {
    copy_tree(&rendered(preset, frames, extra), dir);
}

/// The rendered sequence of `synth ARGS`, rendered on first use.
fn synth_cache(args: &[&str]) -> std::path::PathBuf {
    use std::collections::HashMap;
    use std::sync::{Arc, Mutex, OnceLock};
    static KEYS: OnceLock<Mutex<HashMap<String, Arc<Mutex<()>>>>> = OnceLock::new();
    let meta = std::fs::metadata(BIN).unwrap();
    let built = meta
        .modified()
        .unwrap()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap();
    let stamp = format!("{}-{}", meta.len(), built.as_nanos());
    let root = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("synth-cache");
    let key: String = args
        .join("_")
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let dir = root.join(&stamp).join(&key);
    // One render per key in this process; other keys render in parallel.
    let lock = KEYS
        .get_or_init(Default::default)
        .lock()
        .unwrap()
        .entry(key.clone())
        .or_default()
        .clone();
    let _held = lock.lock().unwrap();
    if dir.join(".complete").exists() {
        return dir;
    }
    // Renders of older binaries are stale.
    if let Ok(entries) = std::fs::read_dir(&root) {
        for e in entries.flatten() {
            if e.file_name() != std::ffi::OsStr::new(&stamp) {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
    std::fs::create_dir_all(root.join(&stamp)).unwrap();
    // Appended, not `with_extension`: keys differ after a dot ("scale_0.75", "scale_0.75___seed_3")
    // and two of them may render at once in one test process.
    let partial = root
        .join(&stamp)
        .join(format!("{key}.partial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&partial);
    let out = partial.to_str().unwrap();
    rdhslam(&[&["synth", out][..], args, &["-q"]].concat());
    std::fs::write(partial.join(".complete"), b"").unwrap();
    // Another test binary may have finished the same render meanwhile: either copy is whole.
    if std::fs::rename(&partial, &dir).is_err() {
        let _ = std::fs::remove_dir_all(&partial);
    }
    assert!(dir.join(".complete").exists(), "{}", dir.display());
    dir
}

/// Copy the folder `from` to `to` (which must not exist yet), leaving out the cache's marker.
fn copy_tree(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &target);
        } else if e.file_name() != ".complete" {
            std::fs::copy(e.path(), &target).unwrap();
        }
    }
}

/// Largest translation [m] and rotation [rad] difference of two trajectories with the same
/// timestamps.
pub fn largest_pose_differences(
    a: &rdhslam::core::Trajectory,
    b: &rdhslam::core::Trajectory,
) -> (f64, f64) {
    use rdhslam::core::pose::rotation_angle_between;
    assert_eq!(a.timestamps(), b.timestamps());
    a.poses
        .iter()
        .zip(&b.poses)
        .fold((0.0f64, 0.0f64), |(dt, dr), (p, q)| {
            let t =
                (p.world_from_cam.translation.vector - q.world_from_cam.translation.vector).norm();
            let r = rotation_angle_between(&p.world_from_cam, &q.world_from_cam);
            (dt.max(t), dr.max(r))
        })
}

/// `rdhslam run SEQ OUT --deterministic --no-map -q` with `settings` written to `OUT.yaml`
/// beside the output folder.
pub fn run_with_settings(
    seq: &std::path::Path,
    out: &std::path::Path,
    settings: &rdhslam::pipeline::settings::RunSettings,
) {
    run_with_settings_and(seq, out, settings, &[]);
}

/// [`run_with_settings`] with `extra` arguments after the others.
pub fn run_with_settings_and(
    seq: &std::path::Path,
    out: &std::path::Path,
    settings: &rdhslam::pipeline::settings::RunSettings,
    extra: &[&str],
) {
    let file = out.with_extension("yaml");
    std::fs::write(&file, settings.to_yaml()).unwrap();
    let args = [
        "run",
        seq.to_str().unwrap(),
        out.to_str().unwrap(),
        "--settings",
        file.to_str().unwrap(),
        "--deterministic",
        "--no-map",
        "-q",
    ];
    rdhslam(&[&args[..], extra].concat());
}

/// The run.json a run wrote into `out`.
pub fn run_json(out: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap()
}

/// The SE(3)-aligned APE of the run in `out` against the ground truth of the sequence in
/// `seq`.
pub fn se3_ape(seq: &std::path::Path, out: &std::path::Path) -> rdhslam::eval::ApeResult {
    use rdhslam::core::tum::read_tum;
    use rdhslam::eval::{ape, AlignMode, ApeOptions};
    let options = ApeOptions {
        align: AlignMode::Se3,
        ..ApeOptions::default()
    };
    ape(
        &read_tum(&seq.join("groundtruth.txt")).unwrap(),
        &read_tum(&out.join("CameraTrajectory.txt")).unwrap(),
        &options,
    )
    .unwrap()
}

/// SE(3)-aligned ATE RMSE (m) and the associated poses (see `se3_ape`).
pub fn ate(seq: &std::path::Path, out: &std::path::Path) -> (f64, usize) {
    let r = se3_ape(seq, out);
    (r.stats.rmse, r.num_associated)
}

/// The Python of a venv that `scripts/setup` makes in the target folder (`target/VENV`), or the
/// interpreter named by the environment variable `override_var`; `holds` says what the venv is
/// for, in the error when it is missing.
pub fn setup_venv_python(venv: &str, override_var: &str, holds: &str) -> std::path::PathBuf {
    if let Ok(p) = std::env::var(override_var) {
        return std::path::PathBuf::from(p);
    }
    let exe = std::env::current_exe().unwrap();
    // target/<profile>/deps/<test binary>
    let python = exe
        .ancestors()
        .nth(3)
        .unwrap()
        .join(venv)
        .join("bin/python");
    assert!(
        python.exists(),
        "{} missing: run scripts/setup (it makes the venv with {holds})",
        python.display()
    );
    python
}
