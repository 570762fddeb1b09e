//! Helpers shared by the integration tests.

// Each test binary compiles this module and uses only part of it; a failed unwrap is a failed
// test, also in the binaries that do not allow unwrap crate-wide.
#![allow(dead_code, clippy::unwrap_used)]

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

/// Render `frames` frames of a synthetic preset into `dir` (`rdhslam synth`), plus `extra`
/// arguments (a rig, a frame rate).
pub fn synth(dir: &std::path::Path, preset: &str, frames: usize, extra: &[&str]) {
    let (d, n) = (dir.to_str().unwrap(), frames.to_string());
    rdhslam(
        &[
            &["synth", d, "--preset", preset, "--frames", &n, "-q"][..],
            extra,
        ]
        .concat(),
    );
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
