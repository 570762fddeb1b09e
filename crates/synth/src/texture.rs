//! Procedural surface textures, evaluated in surface coordinates in metres.
//!
//! Model: a base colour overlaid with axis-aligned rectangles at three octaves (coarse to fine).
//! Every cell of an octave's grid holds, with probability `density`, one rectangle of random
//! position, size, colour and brightness; the cell's content is a hash of (seed, octave, cell), so
//! the pattern never repeats (no period for matching to alias on) and is identical on every
//! evaluation (the same surface point has the same colour in every camera). Rectangles give
//! FAST/ORB many stable corners, at the three scales. Grids of the octaves are offset against each
//! other so their edges do not line up.

use crate::rng::{mix, unit};

/// `floor` as an integer without a libm call (exact for |x| < 2^52).
#[inline]
pub fn ifloor(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x {
        i - 1
    } else {
        i
    }
}

#[inline]
fn cell_hash(seed: u64, k: u64, a: i64, b: i64) -> u64 {
    mix(seed
        ^ (a as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (b as u64)
            .wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            .rotate_left(29)
        ^ k.wrapping_mul(0x1656_67B1_9E37_79F9))
}

/// A procedural texture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Texture {
    /// What the pattern is a function of.
    pub seed: u64,
    /// Background albedo (linear 0..1 per channel).
    pub base: [f32; 3],
    /// Colours the rectangles take (scaled by a random brightness).
    pub palette: [[f32; 3]; 4],
    /// 0 = plain base colour, 1 = full-contrast rectangles.
    pub contrast: f32,
    /// Cell sizes of the three octaves, metres, coarse to fine.
    pub scales: [f64; 3],
    /// Probability that a cell holds a rectangle.
    pub density: f64,
}

/// The texture at one surface point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TexSample {
    /// Albedo, linear 0..1.
    pub rgb: [f32; 3],
    /// Identifier of the finest rectangle covering the point (0 = background); two points with
    /// the same id and octave lie in one uniformly coloured patch.
    pub patch: u32,
}

impl Texture {
    /// A plain (untextured) surface.
    pub const fn plain(base: [f32; 3]) -> Texture {
        Texture {
            seed: 0,
            base,
            palette: [base; 4],
            contrast: 0.0,
            scales: [1.0, 1.0, 1.0],
            density: 0.0,
        }
    }

    /// The same texture with another seed (for another face of the same object).
    pub fn reseeded(&self, salt: u64) -> Texture {
        Texture {
            seed: mix(self.seed ^ salt.wrapping_mul(0x2545_F491_4F6C_DD1D)),
            ..*self
        }
    }

    /// Evaluate at surface coordinates (u, v) in metres.
    #[inline]
    pub fn eval(&self, u: f64, v: f64) -> TexSample {
        self.eval_cached(u, v, &mut TexCache::default())
    }

    /// [`Texture::eval`] through `cache`, which remembers the cells last evaluated.
    #[inline]
    pub fn eval_cached(&self, u: f64, v: f64, cache: &mut TexCache) -> TexSample {
        let mut rgb = self.base;
        let mut patch = 0u32;
        if self.density <= 0.0 || self.contrast <= 0.0 {
            return TexSample { rgb, patch };
        }
        for (k, (&s, slot)) in self.scales.iter().zip(&mut cache.cells).enumerate() {
            let offset = (k as f64) * 0.37;
            let fu = u / s + offset;
            let fv = v / s + offset * 1.618;
            let (iu, iv) = (ifloor(fu), ifloor(fv));
            let cell = match slot {
                Some(c) if c.seed == self.seed && c.iu == iu && c.iv == iv => *c,
                _ => {
                    let c = Cell::new(self.seed, k as u64, iu, iv);
                    *slot = Some(c);
                    c
                }
            };
            if unit(cell.h) >= self.density {
                continue;
            }
            let (x, y) = (fu - iu as f64, fv - iv as f64);
            let [x0, x1, y0, y1] = cell.rect;
            if x < x0 || x >= x1 || y < y0 || y >= y1 {
                continue;
            }
            let c = cell.c;
            let colour = self.palette[(c & 3) as usize];
            let brightness = 0.3 + 1.0 * unit(c) as f32;
            for (out, col) in rgb.iter_mut().zip(colour) {
                let target = (col * brightness).min(1.0);
                *out = *out * (1.0 - self.contrast) + target * self.contrast;
            }
            patch = ((c >> 32) as u32 & 0x0FFF_FFFF) | (((k as u32) + 1) << 28);
        }
        TexSample { rgb, patch }
    }
}

/// The cells a texture evaluation last visited, one per octave. Neighbouring pixels mostly
/// fall into the same cells, and a cell's rectangle is a pure function of (seed, octave,
/// cell), so remembering it skips the hashing without changing any result.
#[derive(Debug, Clone, Default)]
pub struct TexCache {
    cells: [Option<Cell>; 3],
}

/// One texture cell: its hash, rectangle (x0, x1, y0, y1 in cell units) and colour hash.
#[derive(Debug, Clone, Copy)]
struct Cell {
    seed: u64,
    iu: i64,
    iv: i64,
    h: u64,
    rect: [f64; 4],
    c: u64,
}

impl Cell {
    #[inline]
    fn new(seed: u64, k: u64, iu: i64, iv: i64) -> Cell {
        let h = cell_hash(seed, k, iu, iv);
        let g = mix(h);
        let q = |shift: u32| ((g >> shift) & 0xFFFF) as f64 / 65535.0;
        let x0 = 0.03 + 0.42 * q(0);
        let x1 = x0 + 0.22 + (0.95 - x0 - 0.22) * q(16);
        let y0 = 0.03 + 0.42 * q(32);
        let y1 = y0 + 0.22 + (0.95 - y0 - 0.22) * q(48);
        Cell {
            seed,
            iu,
            iv,
            h,
            rect: [x0, x1, y0, y1],
            c: mix(g),
        }
    }
}

/// Smooth value noise in [-1, 1] at scale `scale` metres (bilinear interpolation of hashed
/// lattice values with a smoothstep); used for gentle temperature and shading variation.
#[inline]
pub fn value_noise(seed: u64, u: f64, v: f64, scale: f64) -> f64 {
    value_noise_cached(seed, u, v, scale, &mut NoiseCache::default())
}

/// The lattice square [`value_noise_cached`] last used: (seed, corner cell, corner values).
#[derive(Debug, Clone, Default)]
pub struct NoiseCache {
    square: Option<(u64, i64, i64, [f64; 4])>,
}

/// [`value_noise`] through `cache` (the lattice values are a pure function of seed and
/// lattice point, so neighbouring pixels share them).
#[inline]
pub fn value_noise_cached(seed: u64, u: f64, v: f64, scale: f64, cache: &mut NoiseCache) -> f64 {
    let (fu, fv) = (u / scale, v / scale);
    let (iu, iv) = (ifloor(fu), ifloor(fv));
    let (x, y) = (fu - iu as f64, fv - iv as f64);
    let sx = x * x * (3.0 - 2.0 * x);
    let sy = y * y * (3.0 - 2.0 * y);
    let [v00, v10, v01, v11] = match cache.square {
        Some((s, a, b, values)) if s == seed && a == iu && b == iv => values,
        _ => {
            let at = |a: i64, b: i64| unit(cell_hash(seed, 7, a, b)) * 2.0 - 1.0;
            let values = [
                at(iu, iv),
                at(iu + 1, iv),
                at(iu, iv + 1),
                at(iu + 1, iv + 1),
            ];
            cache.square = Some((seed, iu, iv, values));
            values
        }
    };
    let a = v00 + (v10 - v00) * sx;
    let b = v01 + (v11 - v01) * sx;
    a + (b - a) * sy
}

/// Named palettes for the room's materials.
pub mod palettes {
    /// Plaster walls: light, muted.
    pub const WALL: [[f32; 3]; 4] = [
        [0.85, 0.80, 0.70],
        [0.45, 0.55, 0.65],
        [0.70, 0.45, 0.40],
        [0.30, 0.32, 0.35],
    ];
    /// Floor tiles and carpet.
    pub const FLOOR: [[f32; 3]; 4] = [
        [0.55, 0.45, 0.35],
        [0.30, 0.30, 0.32],
        [0.70, 0.68, 0.62],
        [0.40, 0.28, 0.20],
    ];
    /// Wood and laminate.
    pub const WOOD: [[f32; 3]; 4] = [
        [0.60, 0.42, 0.25],
        [0.45, 0.30, 0.18],
        [0.80, 0.65, 0.45],
        [0.25, 0.18, 0.12],
    ];
    /// Book spines, posters, packaging: saturated.
    pub const BRIGHT: [[f32; 3]; 4] = [
        [0.85, 0.20, 0.15],
        [0.15, 0.45, 0.85],
        [0.95, 0.80, 0.15],
        [0.20, 0.65, 0.30],
    ];
    /// Cardboard.
    pub const CARDBOARD: [[f32; 3]; 4] = [
        [0.70, 0.55, 0.35],
        [0.55, 0.42, 0.25],
        [0.20, 0.20, 0.22],
        [0.90, 0.88, 0.80],
    ];
    /// Painted metal and plastic.
    pub const PAINTED: [[f32; 3]; 4] = [
        [0.80, 0.82, 0.85],
        [0.25, 0.30, 0.40],
        [0.55, 0.60, 0.55],
        [0.12, 0.12, 0.14],
    ];
    /// Clothing.
    pub const CLOTH: [[f32; 3]; 4] = [
        [0.75, 0.15, 0.20],
        [0.15, 0.25, 0.60],
        [0.90, 0.90, 0.85],
        [0.10, 0.10, 0.12],
    ];
    /// Skin tones.
    pub const SKIN: [[f32; 3]; 4] = [
        [0.85, 0.65, 0.52],
        [0.62, 0.45, 0.33],
        [0.45, 0.30, 0.22],
        [0.92, 0.74, 0.62],
    ];
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tex() -> Texture {
        Texture {
            seed: 11,
            base: [0.5, 0.5, 0.5],
            palette: palettes::BRIGHT,
            contrast: 0.9,
            scales: [0.6, 0.2, 0.07],
            density: 0.7,
        }
    }

    #[test]
    fn texture_is_deterministic_and_varied() {
        let t = tex();
        let mut patches = std::collections::HashSet::new();
        let mut background = 0;
        for i in 0..100 {
            for j in 0..100 {
                let s = t.eval(i as f64 * 0.01, j as f64 * 0.01);
                assert_eq!(s, t.eval(i as f64 * 0.01, j as f64 * 0.01));
                patches.insert(s.patch);
                background += usize::from(s.patch == 0);
            }
        }
        // A 1 m square holds many patches and little bare background.
        assert!(patches.len() > 60, "{} patches", patches.len());
        assert!(
            background < 10_000 * 6 / 10,
            "{background} background samples"
        );
    }

    #[test]
    fn texture_does_not_repeat_under_translation() {
        // Compare a 0.5 m window with windows shifted by whole multiples of every cell size:
        // a periodic pattern would match for some shift.
        let t = tex();
        let window = |du: f64| -> Vec<u32> {
            (0..50)
                .flat_map(|i| (0..50).map(move |j| (i, j)))
                .map(|(i, j)| t.eval(du + i as f64 * 0.01, j as f64 * 0.01).patch)
                .collect()
        };
        let reference = window(0.0);
        for shift in 1..40 {
            let other = window(shift as f64 * 0.6);
            let same = reference.iter().zip(&other).filter(|(a, b)| a == b).count();
            assert!(same < 2500 / 2, "shift {shift}: {same} of 2500 equal");
        }
    }

    #[test]
    fn value_noise_is_bounded_and_continuous() {
        let mut last = value_noise(3, 0.0, 0.3, 0.5);
        for i in 1..1000 {
            let v = value_noise(3, i as f64 * 0.001, 0.3, 0.5);
            assert!((-1.0..=1.0).contains(&v));
            assert!((v - last).abs() < 0.02);
            last = v;
        }
    }
}
