//! The true bodies of a synthetic sequence (`people.jsonl`): every person at every frame, for
//! "is this point near a body at any time" queries.

use anyhow::{Context, Result};
use nalgebra::Point3;
use rdh_synth::people::PartShape;
use rdh_synth::PersonGeometry;
use std::path::Path;

/// Every person at every frame, each with a bounding box grown by a margin for a quick reject.
#[derive(Clone, Debug)]
pub struct Bodies {
    margin: f64,
    people: Vec<([f64; 3], [f64; 3], PersonGeometry)>,
}

impl Bodies {
    /// The bodies of the sequence `seq` (its `people.jsonl`), boxes grown by `margin` metres.
    pub fn read(seq: &Path, margin: f64) -> Result<Self> {
        let path = seq.join("people.jsonl");
        let frames = rdh_synth::read_people_jsonl(&path)
            .with_context(|| format!("{}: cannot read the true bodies", path.display()))?;
        Ok(Self::new(frames.into_iter().flat_map(|f| f.people), margin))
    }

    /// Bodies from person instances, boxes grown by `margin` metres.
    pub fn new(persons: impl IntoIterator<Item = PersonGeometry>, margin: f64) -> Self {
        let people = persons
            .into_iter()
            .map(|p| {
                let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
                let mut grow = |c: [f64; 3], r: f64| {
                    for i in 0..3 {
                        lo[i] = lo[i].min(c[i] - r - margin);
                        hi[i] = hi[i].max(c[i] + r + margin);
                    }
                };
                for part in &p.parts {
                    match &part.shape {
                        PartShape::Capsule { a, b, radius } => {
                            grow(*a, *radius);
                            grow(*b, *radius);
                        }
                        PartShape::Sphere { center, radius } => grow(*center, *radius),
                        PartShape::Ellipsoid { center, radii, .. } => {
                            grow(*center, radii.iter().copied().fold(0.0, f64::max))
                        }
                    }
                }
                (lo, hi, p)
            })
            .collect();
        Bodies { margin, people }
    }

    /// Person instances (people times frames).
    pub fn len(&self) -> usize {
        self.people.len()
    }

    /// Whether there are no people at all.
    pub fn is_empty(&self) -> bool {
        self.people.is_empty()
    }

    /// Whether `p` is within `d` metres of any body at any frame (the box reject is used when
    /// `d` is within the margin).
    pub fn near(&self, p: &Point3<f64>, d: f64) -> bool {
        let use_box = d <= self.margin;
        self.people.iter().any(|(lo, hi, person)| {
            (!use_box || (0..3).all(|i| p[i] >= lo[i] && p[i] <= hi[i])) && person.distance(p) <= d
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rdh_synth::people::PartGeometry;

    fn ball(center: [f64; 3], radius: f64) -> PersonGeometry {
        PersonGeometry {
            id: 1,
            behaviour: "standing".to_owned(),
            parts: vec![PartGeometry {
                name: "head".to_owned(),
                shape: PartShape::Sphere { center, radius },
            }],
        }
    }

    #[test]
    fn near_is_the_distance_to_the_nearest_body_surface() {
        let bodies = Bodies::new([ball([0.0; 3], 0.1), ball([2.0, 0.0, 0.0], 0.2)], 0.05);
        assert_eq!(bodies.len(), 2);
        assert!(bodies.near(&Point3::new(0.149, 0.0, 0.0), 0.05));
        assert!(!bodies.near(&Point3::new(0.151, 0.0, 0.0), 0.05));
        assert!(bodies.near(&Point3::new(2.0, 0.249, 0.0), 0.05));
        // Beyond the box margin the exact distance decides.
        assert!(bodies.near(&Point3::new(0.0, 0.0, 0.29), 0.2));
        assert!(!bodies.near(&Point3::new(0.0, 0.0, 0.31), 0.2));
        assert!(!Bodies::new([], 0.05).near(&Point3::origin(), 1.0));
    }
}
