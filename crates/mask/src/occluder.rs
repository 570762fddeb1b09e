//! Warm readings that may come from something too near for the depth camera.
//!
//! A depth camera measures nothing nearer than its minimum range (the Kinect V2: 0.5 m), so a
//! person right in front of the rig leaves a hole in the depth image. Registration then
//! samples the thermal image for the wall pixels beside the hole, and where the thermal
//! camera, a few centimetres to the side, sees the near person instead of that wall (parallax),
//! those wall pixels read warm. Nothing in the depth says so; the line of sight does: a pixel
//! is *possibly hidden* when the thermal camera's ray to its 3D point passes, nearer than the
//! minimum range, in front of depth pixels that measured nothing. A warm reading there is
//! not evidence of a person at the pixel's depth, so the mask calls it unknown.
//!
//! The ray is sampled at four depths between 0.4x and 1x the minimum range; those inside the
//! depth image (at least two) must all land on holes: a near person fills a large part of the
//! view, while edge shadows and speckle (thin holes) do not. A large hole that is not near (a
//! window beyond the range, a black surface) beside a warm person makes their pixels on that
//! side unknown as well: the depth cannot tell the two apart.

use nalgebra::{Point3, Vector3};
use rdh_core::{PinholeCamera, Rig};

use crate::band::Rect;
use crate::{STATIC, UNKNOWN};

/// Nearest depth the rig's depth camera measures, metres (the Kinect V2's and the synthetic
/// sensor's).
pub const DEPTH_MIN_RANGE: f64 = 0.5;
/// Depths along the thermal ray, as fractions of [`DEPTH_MIN_RANGE`].
const SAMPLES: [f64; 4] = [1.0, 0.8, 0.6, 0.4];
/// Side of the cells that share one test, pixels.
const CELL: usize = 8;

/// The thermal camera's centre in the depth camera's frame and the depth camera's model.
#[derive(Debug, Clone)]
pub(crate) struct NearOccluderTest {
    centre: Vector3<f64>,
    depth_camera: PinholeCamera,
}

impl NearOccluderTest {
    /// The test for `rig`, when it has a thermal camera.
    pub(crate) fn new(rig: &Rig) -> Option<NearOccluderTest> {
        let t = rig.thermal.as_ref()?;
        let centre = t.thermal_from_depth.inverse().translation.vector;
        Some(NearOccluderTest {
            centre,
            depth_camera: rig.depth,
        })
    }

    /// Whether the thermal camera's ray to `p` (depth frame) passes in front of depth holes
    /// at the sampled depths nearer than the minimum range: at least two of them inside the
    /// depth image, and none on a measured depth.
    fn possibly_hidden(&self, p: &Vector3<f64>, depth: &[f32]) -> bool {
        let c = &self.centre;
        let w = self.depth_camera.width;
        if p.z - c.z < 1e-9 {
            return false;
        }
        let mut holes = 0;
        for f in SAMPLES {
            let z = f * DEPTH_MIN_RANGE;
            let s = (z - c.z) / (p.z - c.z);
            if z >= p.z || !(0.0..1.0).contains(&s) {
                return false;
            }
            let x = c + s * (p - c);
            let Some(q) = self.depth_camera.project(&Point3::from(x)) else {
                continue;
            };
            if !self.depth_camera.contains(&q) {
                continue;
            }
            let (u, v) = (q.x.round().max(0.0) as usize, q.y.round().max(0.0) as usize);
            match depth.get(v * w + u) {
                Some(&d) if d > 0.0 => return false,
                Some(_) => holes += 1,
                None => {}
            }
        }
        holes >= 2
    }

    /// Clears the possibly hidden pixels of the opened band (`opened`, over `roi`) and marks
    /// them unknown in `out`. The test runs once per cell of
    /// [`CELL`] x [`CELL`] pixels, on its first band pixel with depth: the parallax it looks
    /// for spans tens of pixels, and a test per pixel would cost as much as the rest of the
    /// mask.
    pub(crate) fn hide(
        &self,
        opened: &mut [u8],
        roi: Rect,
        depth: &[f32],
        bearings: &[[f32; 2]],
        out: &mut [u8],
    ) {
        let w = self.depth_camera.width;
        for y0 in (0..roi.h).step_by(CELL) {
            let rows = y0..(y0 + CELL).min(roi.h);
            for x0 in (0..roi.w).step_by(CELL) {
                let cols = x0..(x0 + CELL).min(roi.w);
                // The cell's first band pixel with depth, if any.
                let first = rows.clone().find_map(|y| {
                    let row = &opened[y * roi.w + cols.start..y * roi.w + cols.end];
                    // Most rows of most cells are outside the band: one OR over the row.
                    if row.iter().fold(0, |a, &b| a | b) == 0 {
                        return None;
                    }
                    row.iter().enumerate().find_map(|(k, &b)| {
                        let i = (roi.y + y) * w + roi.x + cols.start + k;
                        (b != 0 && depth[i] > 0.0 && bearings[i][0].is_finite()).then_some(i)
                    })
                });
                let Some(i) = first else { continue };
                let z = f64::from(depth[i]);
                let [bx, by] = bearings[i];
                let p = Vector3::new(f64::from(bx) * z, f64::from(by) * z, z);
                if !self.possibly_hidden(&p, depth) {
                    continue;
                }
                for y in rows.clone() {
                    for x in cols.clone() {
                        let band = &mut opened[y * roi.w + x];
                        if *band == 0 {
                            continue;
                        }
                        *band = 0;
                        let i = (roi.y + y) * w + roi.x + x;
                        if out[i] == STATIC {
                            out[i] = UNKNOWN;
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use nalgebra::Point2;

    /// The paper rig, a wall at 3 m and a hole where something stands at 0.3 m.
    fn scene(hole: std::ops::Range<usize>) -> (NearOccluderTest, Vec<f32>) {
        let rig = Rig::paper();
        let t = NearOccluderTest::new(&rig).unwrap();
        let (w, h) = (rig.depth.width, rig.depth.height);
        let mut depth = vec![3.0f32; w * h];
        for y in 0..h {
            for x in hole.clone() {
                depth[y * w + x] = 0.0;
            }
        }
        (t, depth)
    }

    fn ray_of(t: &NearOccluderTest, u: f64, v: f64, z: f64) -> Vector3<f64> {
        t.depth_camera
            .unproject(&Point2::new(u, v), z)
            .unwrap()
            .coords
    }

    #[test]
    fn wall_pixels_beside_a_wide_near_hole_are_hidden_on_the_thermal_cameras_side_only() {
        let (t, depth) = scene(150..400);
        // Which side the thermal camera looks past the hole from depends on the baseline's
        // sign; exactly one side of the hole has hidden wall pixels next to it.
        let hidden = |u: f64| t.possibly_hidden(&ray_of(&t, u, 212.0, 3.0), &depth);
        let left = (120..150).filter(|&u| hidden(u as f64)).count();
        let right = (400..430).filter(|&u| hidden(u as f64)).count();
        assert!(
            (left > 0) != (right > 0),
            "left {left}, right {right} hidden pixels"
        );
        // Far from the hole nothing is hidden.
        assert!(!hidden(20.0) && !hidden(500.0));
    }

    #[test]
    fn a_thin_hole_hides_nothing() {
        let (t, depth) = scene(250..254);
        let hidden = (200..320)
            .filter(|&u| t.possibly_hidden(&ray_of(&t, u as f64, 212.0, 3.0), &depth))
            .count();
        assert_eq!(hidden, 0);
    }
}
