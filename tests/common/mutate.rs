//! A small deterministic mutator for the fuzz tests of the file parsers: xorshift64* from a
//! fixed seed, so every CI run feeds the same inputs and a failure names a case that replays.
//!
//! Shared by the root crate's and the member crates' fuzz tests (included by path), so it
//! depends on std only.

// Each test binary uses part of it; a failed unwrap is a failed test.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Duration;

/// How long one case may take before it counts as a hang. Generous: CI machines are slow and
/// two test binaries may share a core; a real hang never returns.
pub const CASE_LIMIT: Duration = Duration::from_secs(10);

/// Little-endian integers that break length and count fields.
const INTERESTING_U32: [u32; 9] = [
    0,
    1,
    2,
    0x7f,
    0x80,
    0xff,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
];
const INTERESTING_U64: [u64; 7] = [0, 1, 0x7fff_ffff, 1 << 31, 1 << 32, 1 << 60, u64::MAX];
const INTERESTING_BYTES: [u8; 6] = [0, 1, 0x7f, 0x80, 0xff, b'\n'];

/// Tokens spliced into text: numbers at and past every limit, and YAML / list syntax.
const TEXT_TOKENS: [&str; 28] = [
    "999999999",
    "99999999999999999999",
    "2147483648",
    "-2147483649",
    "18446744073709551616",
    "-1",
    "0",
    "-0",
    "1e308",
    "1e-320",
    "nan",
    "inf",
    "-inf",
    ".nan",
    "0x1f",
    "\0",
    ":",
    ": ",
    "[",
    "]",
    "{",
    "\"",
    "'",
    "%YAML:1.0",
    "---",
    "!!opencv-matrix",
    "&a *a",
    "\t",
];

/// The deterministic source of every mutation.
pub struct Mutator(u64);

impl Mutator {
    /// A generator from `seed` (any value; 0 is remapped).
    pub fn new(seed: u64) -> Self {
        Self(seed.max(1))
    }

    /// The next 64 random bits (xorshift64*).
    pub fn next_u64(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `0..n` (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }

    /// True with probability 1/`n`.
    pub fn one_in(&mut self, n: usize) -> bool {
        self.below(n) == 0
    }

    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }

    /// `n` random bytes.
    pub fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next_u64() as u8).collect()
    }

    /// Random bytes of a random length up to `max`.
    pub fn random_bytes(&mut self, max: usize) -> Vec<u8> {
        let n = self.below(max + 1);
        self.bytes(n)
    }

    /// `input` with one to four stacked byte-level mutations.
    pub fn mutate(&mut self, input: &[u8]) -> Vec<u8> {
        let mut out = input.to_vec();
        for _ in 0..1 + self.below(4) {
            self.mutate_once(&mut out);
        }
        out
    }

    /// One byte-level mutation in place.
    pub fn mutate_once(&mut self, out: &mut Vec<u8>) {
        let n = out.len();
        if n == 0 {
            let extra = self.random_bytes(16);
            out.extend(extra);
            return;
        }
        match self.below(10) {
            0 => {
                let i = self.below(n);
                out[i] ^= 1 << self.below(8);
            }
            1 => {
                let i = self.below(n);
                out[i] = *self.pick(&INTERESTING_BYTES);
            }
            2 => {
                let v = self.pick(&INTERESTING_U32).to_le_bytes();
                let i = self.below(n);
                let k = v.len().min(n - i);
                out[i..i + k].copy_from_slice(&v[..k]);
            }
            3 => {
                let v = self.pick(&INTERESTING_U64).to_le_bytes();
                let i = self.below(n);
                let k = v.len().min(n - i);
                out[i..i + k].copy_from_slice(&v[..k]);
            }
            4 => {
                let i = self.below(n + 1);
                let len = 1 + self.below(16);
                let extra = self.bytes(len);
                out.splice(i..i, extra);
            }
            5 => {
                let i = self.below(n);
                let len = 1 + self.below((n - i).min(64));
                out.drain(i..i + len);
            }
            6 => out.truncate(self.below(n)),
            7 => {
                let i = self.below(n);
                let len = 1 + self.below((n - i).min(256));
                let chunk = out[i..i + len].to_vec();
                let at = self.below(n + 1);
                out.splice(at..at, chunk);
            }
            8 => {
                // Overwrite a range with a copy of another one (moves fields around).
                let (a, b) = (self.below(n), self.below(n));
                let len = 1 + self.below((n - a.max(b)).min(64));
                let chunk = out[a..a + len].to_vec();
                out[b..b + len].copy_from_slice(&chunk);
            }
            _ => {
                let i = self.below(n);
                let len = 1 + self.below((n - i).min(8));
                let noise = self.bytes(len);
                out[i..i + len].copy_from_slice(&noise);
            }
        }
    }

    /// `input` with one to four stacked mutations, text-aware ones (numbers replaced by
    /// extreme ones, tokens spliced in, lines dropped, doubled or swapped) mixed with the
    /// byte-level ones. The result need not be UTF-8.
    pub fn mutate_text(&mut self, input: &str) -> Vec<u8> {
        let mut out = input.as_bytes().to_vec();
        for _ in 0..1 + self.below(4) {
            match self.below(6) {
                0 => self.replace_number(&mut out),
                1 => {
                    let token = self.pick(&TEXT_TOKENS).as_bytes().to_vec();
                    let at = self.below(out.len() + 1);
                    out.splice(at..at, token);
                }
                2 => self.edit_lines(&mut out),
                _ => self.mutate_once(&mut out),
            }
        }
        out
    }

    /// The text of `mutate_text`, made valid UTF-8, for parsers that take `&str`.
    pub fn mutate_str(&mut self, input: &str) -> String {
        String::from_utf8_lossy(&self.mutate_text(input)).into_owned()
    }

    /// Replace one run of digits (with its sign, point and exponent) by an extreme token.
    fn replace_number(&mut self, out: &mut Vec<u8>) {
        let starts: Vec<usize> = (0..out.len())
            .filter(|&i| out[i].is_ascii_digit() && (i == 0 || !out[i - 1].is_ascii_digit()))
            .collect();
        if starts.is_empty() {
            return;
        }
        let start = *self.pick(&starts);
        let mut end = start;
        while end < out.len() && (out[end].is_ascii_digit() || b".eE+-".contains(&out[end])) {
            end += 1;
        }
        let token = self.pick(&TEXT_TOKENS[..15]).as_bytes().to_vec();
        out.splice(start..end, token);
    }

    /// Drop, double or swap whole lines.
    fn edit_lines(&mut self, out: &mut Vec<u8>) {
        let mut lines: Vec<Vec<u8>> = out.split(|b| *b == b'\n').map(<[u8]>::to_vec).collect();
        let n = lines.len();
        match self.below(3) {
            0 if n > 1 => {
                lines.remove(self.below(n));
            }
            1 => {
                let i = self.below(n);
                let copies = if self.one_in(4) { 50 } else { 1 };
                for _ in 0..copies {
                    lines.insert(i, lines[i].clone());
                }
            }
            _ => {
                let (a, b) = (self.below(n), self.below(n));
                lines.swap(a, b);
            }
        }
        *out = lines.join(&b'\n');
    }
}

/// Run `f` on a thread of its own and wait at most [`CASE_LIMIT`] for it: a panic or a hang
/// fails the test naming `case`, and `input` (when given) is kept under the temporary folder
/// so the case can be replayed.
pub fn guarded<R: Send + 'static>(
    case: &str,
    input: Option<&[u8]>,
    f: impl FnOnce() -> R + Send + 'static,
) -> R {
    let (tx, rx) = mpsc::channel();
    let worker = std::thread::spawn(move || {
        let r = f();
        let _ = tx.send(());
        r
    });
    let outcome = rx.recv_timeout(CASE_LIMIT);
    let kept = || input.map(|bytes| keep_failure(case, bytes));
    match outcome {
        Ok(()) | Err(mpsc::RecvTimeoutError::Disconnected) => match worker.join() {
            Ok(r) => r,
            Err(_) => panic!("{case}: the parser panicked (input kept as {:?})", kept()),
        },
        Err(mpsc::RecvTimeoutError::Timeout) => panic!(
            "{case}: the parser did not return within {CASE_LIMIT:?} (input kept as {:?})",
            kept()
        ),
    }
}

/// Keep a failing input where a developer can pick it up for a regression case.
pub fn keep_failure(case: &str, bytes: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join("rdhslam-fuzz-failures");
    let _ = std::fs::create_dir_all(&dir);
    let name: String = case
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    let path = dir.join(name);
    let _ = std::fs::write(&path, bytes);
    path
}

/// The process's peak resident set (VmHWM), in bytes; 0 where /proc is not available.
pub fn peak_rss() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

/// Generous bound on what one parse of a small damaged file may add to the peak resident
/// set: far below any allocation driven by a corrupt count, far above the parsers' needs.
pub const RSS_BOUND: u64 = 200 << 20;
