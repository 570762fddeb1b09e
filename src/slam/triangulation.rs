//! Local mapping's new points from matched keypoints (`cpp/src/mapping/triangulation.cc`),
//! called on one pair of keyframes so a test can check it against known geometry. In a run it
//! is part of local mapping (settings `LocalMapping.triangulation`), counted in
//! [`super::MappingStats`].

use super::pose::to_vector;
use super::system::to_ffi_settings;
use super::{OrbKeypoint, SlamError, SlamSettings, DESCRIPTOR_BYTES};
use crate::ffi;
use nalgebra::{Isometry3, Point3};

/// One keyframe: pose, undistorted keypoints, their descriptors and depth.
#[derive(Clone, Copy, Debug)]
pub struct TriangulationKeyframe<'a> {
    /// T_c_w.
    pub cam_from_world: Isometry3<f64>,
    /// Keypoints in the keyframe's (undistorted) image.
    pub keypoints: &'a [OrbKeypoint],
    /// [`DESCRIPTOR_BYTES`] per keypoint.
    pub descriptors: &'a [u8],
    /// Depth per keypoint, metres; 0 where there is none.
    pub depth: &'a [f32],
}

/// A new map point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NewPoint {
    /// Keypoint in the first keyframe.
    pub index_a: usize,
    /// Keypoint in the second keyframe.
    pub index_b: usize,
    /// World position, metres.
    pub position: Point3<f64>,
    /// Triangulated from the two rays; `false`: placed by a keypoint's depth, which gives more
    /// parallax than the rays.
    pub triangulated: bool,
}

/// What triangulation between two keyframes did.
#[derive(Clone, Debug, PartialEq)]
pub struct PairTriangulation {
    /// The pair was searched (its baseline is at least the virtual stereo baseline).
    pub searched: bool,
    /// Keypoint matches that passed the descriptor, epipolar and orientation tests.
    pub matches: usize,
    /// The points made from them (each passed the depth, reprojection and scale tests).
    pub points: Vec<NewPoint>,
}

/// Make new points from keypoints of `a` matched in `b`, as local mapping does for a new
/// keyframe and one covisible keyframe (here without a vocabulary, so every pair of keypoints
/// is a candidate). Errors: bad settings, buffer lengths that do not match the keypoint
/// count, a keypoint level outside the pyramid.
pub fn triangulate_keyframe_pair(
    settings: &SlamSettings,
    a: &TriangulationKeyframe<'_>,
    b: &TriangulationKeyframe<'_>,
) -> Result<PairTriangulation, SlamError> {
    let view = |k: &TriangulationKeyframe<'_>| -> Result<ffi::TriangulationView, SlamError> {
        if k.descriptors.len() != k.keypoints.len() * DESCRIPTOR_BYTES {
            return Err(SlamError::InvalidArgument(format!(
                "{} keypoints need {} descriptor bytes, got {}",
                k.keypoints.len(),
                k.keypoints.len() * DESCRIPTOR_BYTES,
                k.descriptors.len()
            )));
        }
        Ok(ffi::TriangulationView {
            cam_from_world: to_vector(&k.cam_from_world),
            keypoints: k
                .keypoints
                .iter()
                .map(|p| ffi::OrbKeypoint {
                    x: p.x,
                    y: p.y,
                    level: p.level,
                    angle: p.angle,
                    response: p.response,
                    size: p.size,
                })
                .collect(),
            descriptors: k.descriptors.to_vec(),
            depth: k.depth.to_vec(),
        })
    };
    let r = ffi::triangulate_keyframe_pair(&to_ffi_settings(settings)?, &view(a)?, &view(b)?)?;
    Ok(PairTriangulation {
        searched: r.pairs > 0,
        matches: usize::try_from(r.matches).unwrap_or(0),
        points: r
            .points
            .iter()
            .map(|p| NewPoint {
                index_a: p.index_a,
                index_b: p.index_b,
                position: Point3::new(p.position.x, p.position.y, p.position.z),
                triangulated: p.triangulated,
            })
            .collect(),
    })
}
