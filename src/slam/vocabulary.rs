//! The place-recognition vocabulary (C++ `rdh::place::Vocabulary`) behind a safe handle.
//!
//! Model (DBoW2's, see `cpp/include/rdh/place/vocabulary.h`): a tree of branching k and depth
//! L over 256-bit ORB descriptors, built by hierarchical k-majority clustering (k-medians under
//! the Hamming distance, k-means++ seeding from a fixed seed, so training is repeatable); the
//! leaves are the words, weighted by IDF `log(N / n_i)` over the training images. An image's
//! bag of words is the L1-normalised sum of its features' word weights; two images compare by
//! DBoW2's L1 score `1 - 0.5 |a - b|_1` (1 = same words in the same proportions, 0 = none in
//! common). Files are DBoW2's text format, so ORB-SLAM2's `ORBvoc.txt` loads.

use super::{write_atomically, SlamError, DESCRIPTOR_BYTES};
use crate::ffi;
use std::path::Path;

/// Training options.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrainOptions {
    /// Branching factor k (2..=20).
    pub branching: i32,
    /// Depth L (1..=10); at most k^L words.
    pub depth: i32,
    /// Seed of the k-means++ initialisation.
    pub seed: u64,
    /// Assignment rounds per clustering at most.
    pub max_iterations: i32,
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            branching: 10,
            depth: 4,
            seed: 1,
            max_iterations: 20,
        }
    }
}

/// Sizes and types of a vocabulary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct VocabularyInfo {
    /// Branching factor k.
    pub branching: i32,
    /// Depth L.
    pub depth: i32,
    /// Words (leaves).
    pub words: usize,
    /// Nodes, root included.
    pub nodes: usize,
}

/// A bag-of-words vector: (word, weight) by increasing word, L1-normalised.
pub type BowVector = Vec<(u32, f64)>;

/// A vocabulary.
pub struct Vocabulary {
    /// Never null: set from a successful load or train.
    inner: cxx::UniquePtr<ffi::Vocabulary>,
}

impl std::fmt::Debug for Vocabulary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Vocabulary")
            .field("info", &self.info())
            .finish()
    }
}

impl Vocabulary {
    /// Load a DBoW2 text file (e.g. ORB-SLAM2's `ORBvoc.txt`). Errors name the file and, for a
    /// malformed or truncated file, the line.
    pub fn load(path: &Path) -> Result<Self, SlamError> {
        let p = path
            .to_str()
            .ok_or_else(|| SlamError::NonUtf8Path(path.to_owned()))?;
        Self::wrap(ffi::load_vocabulary(p)?)
    }

    /// Train from the descriptors of each training image (32 bytes per descriptor,
    /// concatenated). Errors: bad options, a buffer that is not whole descriptors, no data.
    pub fn train(images: &[Vec<u8>], options: &TrainOptions) -> Result<Self, SlamError> {
        let mut all = Vec::with_capacity(images.iter().map(Vec::len).sum());
        let mut counts = Vec::with_capacity(images.len());
        for (i, d) in images.iter().enumerate() {
            if d.len() % DESCRIPTOR_BYTES != 0 {
                return Err(SlamError::InvalidArgument(format!(
                    "training image {i}: {} bytes is not a whole number of descriptors",
                    d.len()
                )));
            }
            counts.push(d.len() / DESCRIPTOR_BYTES);
            all.extend_from_slice(d);
        }
        let o = ffi::VocabularyTrainOptions {
            branching: options.branching,
            depth: options.depth,
            seed: options.seed,
            max_iterations: options.max_iterations,
        };
        Self::wrap(ffi::train_vocabulary(&all, &counts, &o)?)
    }

    fn wrap(inner: cxx::UniquePtr<ffi::Vocabulary>) -> Result<Self, SlamError> {
        if inner.is_null() {
            return Err(SlamError::Backend("no vocabulary was returned".to_owned()));
        }
        Ok(Self { inner })
    }

    /// Write the DBoW2 text file, atomically.
    pub fn save(&self, path: &Path) -> Result<(), SlamError> {
        write_atomically(path, |tmp| self.inner.save_text(tmp))
    }

    /// Sizes.
    pub fn info(&self) -> VocabularyInfo {
        let i = self.inner.info();
        VocabularyInfo {
            branching: i.branching,
            depth: i.depth,
            words: i.words,
            nodes: i.nodes,
        }
    }

    /// The bag of words of concatenated 32-byte descriptors.
    pub fn bow(&self, descriptors: &[u8]) -> Result<BowVector, SlamError> {
        Ok(self
            .inner
            .bow_vector(descriptors)?
            .into_iter()
            .map(|e| (e.word, e.value))
            .collect())
    }

    /// DBoW2's L1 score of two bags of words, in [0, 1].
    pub fn score(&self, a: &BowVector, b: &BowVector) -> f64 {
        let conv = |v: &BowVector| -> Vec<ffi::BowEntry> {
            v.iter()
                .map(|&(word, value)| ffi::BowEntry { word, value })
                .collect()
        };
        self.inner.bow_score(&conv(a), &conv(b))
    }

    pub(crate) fn ffi(&self) -> &ffi::Vocabulary {
        &self.inner
    }
}
