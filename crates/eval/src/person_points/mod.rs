//! Points that people left in a dense map, measured against a synthetic sequence's ground
//! truth.
//!
//! A map point (in the true world, see [`truth_frame`]) is **near a body** when it is within
//! 5 cm of a true body ([`bodies`], from `people.jsonl`) at any frame, and a **ghost** when it
//! is also farther than 3 cm from the true static surface seen at any frame
//! ([`static_surface`], from `depth_true/` without the person pixels): the floor under a
//! walker's feet or a wall beside them is near a body but not a ghost. Shares are of all the
//! map's points.
//!
//! Only synthetic sequences have this ground truth; [`PersonPointReference::read`] fails with the
//! missing file named for any other sequence.

pub mod bodies;
pub mod point_grid;
pub mod static_surface;
pub mod truth_frame;

use anyhow::Result;
use bodies::Bodies;
use nalgebra::Point3;
use point_grid::PointGrid;
use std::path::Path;

/// A map point this close to a body (metres) is near it.
pub const NEAR_BODY: f64 = 0.05;

/// A point near a body and farther than this from the true static surface (metres) is a ghost.
pub const OFF_SURFACE: f64 = 0.03;

/// Pixel step of the static surface: every 2nd pixel and row of every frame.
pub const SURFACE_STEP: usize = 2;

/// Shares of one map's points near people and left by them.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PersonPointShares {
    /// Points of the map.
    pub points: usize,
    /// Share of them within [`NEAR_BODY`] of a body at any frame (0 for an empty map).
    pub near_body: f64,
    /// Share of them near a body and off the true static surface: the ghosts.
    pub ghosts: f64,
}

/// What the shares are measured against: the true bodies and the true static surface.
#[derive(Clone, Debug)]
pub struct PersonPointReference {
    bodies: Bodies,
    surface: PointGrid,
}

impl PersonPointReference {
    /// The reference of the synthetic sequence `seq` (people.jsonl, calibration.yaml,
    /// groundtruth.txt, truth.txt with mask/ and depth_true/).
    pub fn read(seq: &Path) -> Result<Self> {
        let bodies = Bodies::read(seq, NEAR_BODY)?;
        let surface = static_surface::true_static_surface(seq, SURFACE_STEP, |_| true)?;
        Ok(Self::new(bodies, PointGrid::new(surface, OFF_SURFACE)))
    }

    /// A reference from bodies (boxes grown by at least [`NEAR_BODY`]) and the static surface.
    pub fn new(bodies: Bodies, surface: PointGrid) -> Self {
        PersonPointReference { bodies, surface }
    }

    /// The shares of `map`, points in the true world.
    pub fn shares(&self, map: &[Point3<f64>]) -> PersonPointShares {
        let near_body: Vec<&Point3<f64>> = map
            .iter()
            .filter(|p| self.bodies.near(p, NEAR_BODY))
            .collect();
        let ghosts = near_body
            .iter()
            .filter(|p| !self.surface.near(p, OFF_SURFACE))
            .count();
        let n = map.len().max(1) as f64;
        PersonPointShares {
            points: map.len(),
            near_body: near_body.len() as f64 / n,
            ghosts: ghosts as f64 / n,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rdh_synth::people::{PartGeometry, PartShape};
    use rdh_synth::PersonGeometry;

    #[test]
    fn a_ghost_is_near_a_body_and_off_the_static_surface() {
        // One head at (0, 0, 1.5) of radius 10 cm above a floor at z = 0 that reaches 1.45 m up
        // a wall at x = 0.13 (a surface beside the head).
        let head = PersonGeometry {
            id: 1,
            behaviour: "standing".to_owned(),
            parts: vec![PartGeometry {
                name: "head".to_owned(),
                shape: PartShape::Sphere {
                    center: [0.0, 0.0, 1.5],
                    radius: 0.1,
                },
            }],
        };
        let wall = (0..=145).map(|k| Point3::new(0.13, 0.0, f64::from(k) * 0.01));
        let reference = PersonPointReference::new(
            Bodies::new([head], NEAR_BODY),
            PointGrid::new(wall, OFF_SURFACE),
        );
        let map = [
            Point3::new(0.0, 0.0, 1.62),  // near the head, off the wall: a ghost
            Point3::new(0.12, 0.0, 1.45), // near the head, on the wall
            Point3::new(1.0, 0.0, 1.5),   // far from the head
            Point3::new(0.0, 0.0, 1.5),   // inside the head: a ghost
        ];
        let s = reference.shares(&map);
        assert_eq!(s.points, 4);
        assert!((s.near_body - 0.75).abs() < 1e-12, "{s:?}");
        assert!((s.ghosts - 0.5).abs() < 1e-12, "{s:?}");
        let empty = reference.shares(&[]);
        assert_eq!((empty.points, empty.near_body, empty.ghosts), (0, 0.0, 0.0));
    }
}
