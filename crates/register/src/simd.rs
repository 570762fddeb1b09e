//! Which vector instructions the CPU offers, detected once per registrar.
//!
//! The row loops are plain Rust written so the compiler vectorises them; each is compiled
//! three times (SSE2 baseline, AVX2, AVX-512) and picked by [`Simd`]. None enables FMA, so
//! every variant gives bit for bit the baseline's results.

/// The widest vector instruction set the row loops may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Simd {
    /// SSE2 (every x86-64 CPU), or no x86 at all.
    Baseline,
    /// AVX2: 8 lanes of f32 / u32.
    Avx2,
    /// AVX-512 F/BW/VL/DQ: 16 lanes.
    Avx512,
}

impl Simd {
    /// The CPU's.
    pub(crate) fn detect() -> Simd {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f") && has!("avx512bw") && has!("avx512vl") && has!("avx512dq") {
                return Simd::Avx512;
            }
            if has!("avx2") {
                return Simd::Avx2;
            }
        }
        Simd::Baseline
    }
}
