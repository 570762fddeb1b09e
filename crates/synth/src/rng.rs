//! Deterministic hashing and random numbers.
//!
//! Everything random in the synthetic world is a pure function of the seed and of what is being
//! drawn (frame, stream, pixel, texture cell), so the output does not depend on thread scheduling:
//! the same seed gives byte-identical files.

/// SplitMix64's finaliser: a fast, well-mixing 64-bit hash.
#[inline]
pub fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Hash of two words.
#[inline]
pub fn hash2(a: u64, b: u64) -> u64 {
    mix(a ^ mix(b).rotate_left(23))
}

/// Hash of a seed and three small integers (texture cells, pixels).
#[inline]
pub fn hash3(seed: u64, a: i64, b: i64, c: i64) -> u64 {
    let h = mix(seed ^ (a as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let h = mix(h ^ (b as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F));
    mix(h ^ (c as u64).wrapping_mul(0x1656_67B1_9E37_79F9))
}

/// A uniform number in [0, 1) from a hash.
#[inline]
pub fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// An approximately standard normal number from a hash (sum of four 16-bit uniforms,
/// rescaled to unit variance; bounded by ±3.46, good enough for sensor noise).
#[inline]
pub fn gauss(h: u64) -> f64 {
    let s = (h & 0xFFFF) + ((h >> 16) & 0xFFFF) + ((h >> 32) & 0xFFFF) + (h >> 48);
    (s as f64 / 65535.0 - 2.0) * 3.0f64.sqrt()
}

/// A small sequential generator (SplitMix64) for scene construction.
#[derive(Debug, Clone)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// A generator for `seed` and a purpose tag (so independent draws do not correlate).
    pub fn new(seed: u64, tag: u64) -> Self {
        Rng {
            state: hash2(seed, tag),
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        mix(self.state)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        unit(self.next_u64())
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Uniform integer in 0..n (n > 0).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n.saturating_sub(1))
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_has_unit_variance_and_zero_mean() {
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for i in 0..n {
            let g = gauss(mix(i));
            s += g;
            s2 += g * g;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var - 1.0).abs() < 0.02, "variance {var}");
    }

    #[test]
    fn generator_is_deterministic_and_uniform() {
        let mut a = Rng::new(7, 1);
        let mut b = Rng::new(7, 1);
        let xs: Vec<f64> = (0..1000).map(|_| a.uniform()).collect();
        let ys: Vec<f64> = (0..1000).map(|_| b.uniform()).collect();
        assert_eq!(xs, ys);
        let mean = xs.iter().sum::<f64>() / 1000.0;
        assert!((mean - 0.5).abs() < 0.05);
        assert_ne!(Rng::new(7, 2).next_u64(), Rng::new(7, 1).next_u64());
    }
}
