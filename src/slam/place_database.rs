//! The keyframe database of place recognition (C++ `rdh::place::KeyframeDatabase`) on its own,
//! for checking the relocalisation query; inside the SLAM system the map owns one.
//!
//! Model (ORB-SLAM2's): an inverted index word -> keyframes. A query scores the keyframes that
//! share more than 0.8 x the largest number of shared words, sums each one's score with those
//! of its scored covisible keyframes, and returns the groups (each by its best keyframe)
//! scoring at least 0.75 x the best group, best first.

use super::vocabulary::BowVector;
use crate::ffi;

/// One relocalisation candidate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaceCandidate {
    /// The group's best keyframe.
    pub keyframe: i64,
    /// Its own L1 score against the query.
    pub score: f64,
    /// The score accumulated over its covisibility group.
    pub group_score: f64,
}

/// A keyframe database with its own covisibility lists.
pub struct KeyframeDatabase {
    inner: cxx::UniquePtr<ffi::PlaceDatabase>,
}

impl std::fmt::Debug for KeyframeDatabase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KeyframeDatabase")
            .field("len", &self.len())
            .finish()
    }
}

impl Default for KeyframeDatabase {
    fn default() -> Self {
        Self::new()
    }
}

fn entries(bow: &BowVector) -> Vec<ffi::BowEntry> {
    bow.iter()
        .map(|&(word, value)| ffi::BowEntry { word, value })
        .collect()
}

impl KeyframeDatabase {
    /// An empty database.
    pub fn new() -> Self {
        Self {
            inner: ffi::new_place_database(),
        }
    }

    /// Add (or replace) a keyframe's bag of words.
    pub fn add(&mut self, keyframe: i64, bow: &BowVector) {
        self.inner.pin_mut().add(keyframe, &entries(bow));
    }

    /// Remove a keyframe, as local mapping does when it culls one.
    pub fn erase(&mut self, keyframe: i64) {
        self.inner.pin_mut().erase(keyframe);
    }

    /// Set the covisible keyframes of a keyframe (the map's graph in the SLAM system).
    pub fn set_covisibles(&mut self, keyframe: i64, covisibles: &[i64]) {
        self.inner.pin_mut().set_covisibles(keyframe, covisibles);
    }

    /// Keyframes in the database.
    pub fn len(&self) -> usize {
        self.inner.size()
    }

    /// Whether it is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Relocalisation candidates of a bag of words, best group first.
    pub fn query(&self, bow: &BowVector) -> Vec<PlaceCandidate> {
        self.inner
            .query(&entries(bow))
            .into_iter()
            .map(|m| PlaceCandidate {
                keyframe: m.keyframe,
                score: m.score,
                group_score: m.group_score,
            })
            .collect()
    }
}
