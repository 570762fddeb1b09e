//! Loop closing of the SLAM core (C++, `cpp/include/rdh/loop/loop_closing.h`): settings, the
//! loops it closed and its counters (its building blocks are checked one by one through
//! `slam::test_hooks`).
//!
//! Model: ORB-SLAM2's loop closing in SE(3) (depth gives the scale): consistent BoW candidates,
//! SE(3) RANSAC on 3D-3D matches, refinement by pose optimisation, fusion of duplicated points,
//! pose-graph optimisation of the essential graph and a global bundle adjustment, all on Ceres.
//! It needs the vocabulary ([`SlamSystem::set_vocabulary`]); without one no loop is detected.

use super::super::SlamError;
use super::SlamSystem;
use crate::ffi;

/// Loop closing settings; defaults are ORB-SLAM2's.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LoopClosingSettings {
    /// Loop closing on.
    pub enabled: bool,
    /// Global bundle adjustment after each loop.
    pub global_bundle_adjustment: bool,
    /// Consecutive keyframes that must recognise the place before a loop is tried.
    pub min_consistency: i32,
    /// Keyframes between two loops.
    pub min_keyframes_between: i32,
    /// BoW matches needed to try a candidate.
    pub min_bow_matches: i32,
    /// Inliers of the refined loop pose needed to accept the loop.
    pub min_inliers: i32,
}

impl Default for LoopClosingSettings {
    fn default() -> Self {
        Self {
            enabled: true,
            global_bundle_adjustment: true,
            min_consistency: 3,
            min_keyframes_between: 10,
            min_bow_matches: 20,
            min_inliers: 40,
        }
    }
}

/// One closed loop (for run.json).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LoopEvent {
    /// Tracked-frame index of the keyframe that detected the loop.
    pub frame_index: i64,
    /// Its timestamp, seconds.
    pub timestamp: f64,
    /// Its keyframe id.
    pub keyframe: i64,
    /// The keyframe matched on the other side of the loop.
    pub loop_keyframe: i64,
    /// That keyframe's tracked-frame index.
    pub loop_frame_index: i64,
    /// BoW-guided matches.
    pub bow_matches: i32,
    /// 3D-3D RANSAC inliers.
    pub ransac_inliers: i32,
    /// Inliers of the refined pose.
    pub inliers: i32,
    /// How far the detecting keyframe moved (camera centre), metres.
    pub correction_m: f64,
    /// Its rotation correction, degrees.
    pub correction_deg: f64,
    /// Duplicated points fused.
    pub points_fused: i32,
    /// New covisibility edges across the loop.
    pub loop_edges: i32,
    /// Keyframes in the pose graph.
    pub graph_keyframes: i32,
    /// Edges of the pose graph.
    pub graph_edges: i32,
    /// The global bundle adjustment finished and was applied.
    pub global_ba_done: bool,
    /// The loop joined two maps: the tracker had started a new one after a lost stretch
    /// ([`crate::slam::SlamSettings::relocalisation_frames`]), and from here the two are one.
    pub merged_maps: bool,
    /// The loop's correction was at most 5 % of the camera path since the loop keyframe and at
    /// most 15 degrees, so the poses chained across the lost stretches on its way were taken as
    /// nearly right: their gap edges weighed 3 / (frames across the gap) instead of 0.01.
    pub gap_trusted: bool,
    /// Maps joined to the oldest one the loop touched: 1 for two maps, more when a trusted loop
    /// walked through maps between them (0 within one map).
    pub maps_joined: i32,
    /// Correction and pose graph, ms.
    pub ms_correction: f64,
    /// Global bundle adjustment, ms.
    pub ms_global_ba: f64,
}

/// Loop closing counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct LoopCounters {
    /// Keyframes checked for a loop.
    pub keyframes_checked: i64,
    /// Consistent candidates found.
    pub consistent_candidates: i64,
    /// Candidates rejected by the geometric check (the sum of the three stages below).
    pub transform_rejected: i64,
    /// Rejected with fewer BoW matches than `min_bow_matches`.
    pub rejected_bow: i64,
    /// Rejected because SE(3) RANSAC found no pose.
    pub rejected_ransac: i64,
    /// Rejected with fewer than `min_inliers` inliers after the projection search and pose
    /// optimisation.
    pub rejected_inliers: i64,
    /// Most BoW matches of any rejected candidate.
    pub best_rejected_bow: i32,
    /// Most RANSAC inliers of any rejected candidate.
    pub best_rejected_ransac: i32,
    /// Most refined inliers of any rejected candidate.
    pub best_rejected_inliers: i32,
    /// Loops closed.
    pub loops_closed: i64,
    /// Global bundle adjustments applied.
    pub global_bas: i64,
    /// Global bundle adjustments interrupted by a newer loop.
    pub global_bas_interrupted: i64,
}

impl SlamSystem {
    /// Configure loop closing (on by default). Errors: bad values, or after the first frame.
    pub fn configure_loop_closing(&mut self, s: &LoopClosingSettings) -> Result<(), SlamError> {
        let f = ffi::LoopClosingSettings {
            enabled: s.enabled,
            global_bundle_adjustment: s.global_bundle_adjustment,
            min_consistency: s.min_consistency,
            min_keyframes_between: s.min_keyframes_between,
            min_bow_matches: s.min_bow_matches,
            min_inliers: s.min_inliers,
        };
        ffi::configure_loop_closing(self.inner.pin_mut(), &f)?;
        Ok(())
    }

    /// The loops closed so far (call [`SlamSystem::finish`] first in threaded mode).
    pub fn loop_events(&self) -> Vec<LoopEvent> {
        ffi::loop_events(&self.inner)
            .iter()
            .map(|e| LoopEvent {
                frame_index: e.frame_index,
                timestamp: e.timestamp,
                keyframe: e.keyframe,
                loop_keyframe: e.loop_keyframe,
                loop_frame_index: e.loop_frame_index,
                bow_matches: e.bow_matches,
                ransac_inliers: e.ransac_inliers,
                inliers: e.inliers,
                correction_m: e.correction_m,
                correction_deg: e.correction_deg,
                points_fused: e.points_fused,
                loop_edges: e.loop_edges,
                graph_keyframes: e.graph_keyframes,
                graph_edges: e.graph_edges,
                global_ba_done: e.global_ba_done,
                merged_maps: e.merged_maps,
                gap_trusted: e.gap_trusted,
                maps_joined: e.maps_joined,
                ms_correction: e.ms_correction,
                ms_global_ba: e.ms_global_ba,
            })
            .collect()
    }

    /// Loop closing counters so far.
    pub fn loop_counters(&self) -> LoopCounters {
        let c = ffi::loop_counters(&self.inner);
        LoopCounters {
            keyframes_checked: c.keyframes_checked,
            consistent_candidates: c.consistent_candidates,
            transform_rejected: c.transform_rejected,
            rejected_bow: c.rejected_bow,
            rejected_ransac: c.rejected_ransac,
            rejected_inliers: c.rejected_inliers,
            best_rejected_bow: c.best_rejected_bow,
            best_rejected_ransac: c.best_rejected_ransac,
            best_rejected_inliers: c.best_rejected_inliers,
            loops_closed: c.loops_closed,
            global_bas: c.global_bas,
            global_bas_interrupted: c.global_bas_interrupted,
        }
    }
}
