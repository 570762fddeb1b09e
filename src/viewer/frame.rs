//! What is logged per frame and per keyframe.

use super::encode;
use crate::ffi::MaskValue;
use crate::pipeline::TrackedFrame;
use crate::slam::{SlamSystem, TrackingState};
use anyhow::{Context, Result};
use rdh_core::undistort::Undistorter;
use rdh_core::{Pose, Rig};
use rerun::{
    AnnotationContext, ChannelDatatype, Color, EncodedDepthImage, EncodedImage, ImageFormat,
    LineStrips3D, MediaType, Pinhole, Points2D, Points3D, Rgba32, Scalars, SegmentationImage,
    TextLog, Transform3D,
};

/// The camera entity; its image plane is `CAMERA/image`.
pub const CAMERA: &str = "world/camera";
/// The image plane the tracker's images and keypoints live in.
pub const IMAGE: &str = "world/camera/image";

const INLIER: [u8; 3] = [40, 200, 80];
const OUTLIER: [u8; 3] = [230, 60, 40];
const UNMATCHED: [u8; 3] = [90, 140, 255];
const VERIFIED_POINT: [u8; 3] = [60, 190, 90];
const UNVERIFIED_POINT: [u8; 3] = [255, 150, 30];

fn colour([r, g, b]: [u8; 3]) -> Color {
    Color::from_rgb(r, g, b)
}

fn class(value: MaskValue, name: &str, rgba: [u8; 4]) -> (u16, &str, Rgba32) {
    let [r, g, b, a] = rgba;
    (
        u16::from(value.repr),
        name,
        Rgba32::from_unmultiplied_rgba(r, g, b, a),
    )
}

/// The static parts: the pinhole and what the mask's values mean.
pub fn log_camera(stream: &rerun::RecordingStream, rig: &Rig, size: [u32; 2]) -> Result<()> {
    let d = &rig.depth;
    stream.log_static(
        IMAGE,
        &Pinhole::from_focal_length_and_resolution(
            [d.fx as f32, d.fy as f32],
            [size[0] as f32, size[1] as f32],
        )
        .with_principal_point([d.cx as f32, d.cy as f32])
        .with_image_plane_distance(0.25),
    )?;
    stream.log_static(
        format!("{IMAGE}/mask"),
        &AnnotationContext::new([
            class(MaskValue::Static, "static", [0, 0, 0, 0]),
            class(
                MaskValue::Unknown,
                "unknown (outside the thermal view)",
                [255, 200, 0, 60],
            ),
            class(MaskValue::Person, "person", [230, 30, 30, 150]),
        ]),
    )?;
    Ok(())
}

/// An 8-bit image of `channels` channels as a JPEG under `{IMAGE}/{name}`: a fraction of the
/// raw size in the recording.
fn log_jpeg(
    stream: &rerun::RecordingStream,
    name: &str,
    pixels: &[u8],
    size: [u32; 2],
    channels: usize,
) -> Result<()> {
    let jpeg = encode::jpeg(pixels, size, channels)?;
    stream.log(
        format!("{IMAGE}/{name}"),
        &EncodedImage::from_file_contents(jpeg).with_media_type(MediaType::JPEG),
    )?;
    Ok(())
}

/// One tracked frame: pose, images, mask, keypoints, state.
pub fn log_frame(
    stream: &rerun::RecordingStream,
    tracked: &TrackedFrame<'_>,
    undistorter: &Undistorter,
    size: [u32; 2],
) -> Result<()> {
    let prepared = tracked.prepared;
    stream.set_time_sequence("frame", i64::try_from(tracked.index).unwrap_or(i64::MAX));
    stream.set_duration_secs("time", prepared.timestamp());
    if let Some(pose) = tracked.slam.last_frame_pose() {
        stream.log(CAMERA, &transform(&pose.world_from_cam))?;
    }
    let rdh = prepared.rdh();
    let colour = undistorter.rgb(rdh.rgb.data.clone())?;
    log_jpeg(stream, "colour", &colour, size, 3)?;
    let thermal = undistorter.gray(rdh.thermal.data.clone())?;
    log_jpeg(stream, "thermal", &thermal, size, 1)?;
    stream.log(
        format!("{IMAGE}/depth"),
        &EncodedDepthImage::from_file_contents(encode::depth_png(prepared.tracker_depth(), size)?)
            .with_media_type(MediaType::PNG)
            .with_meter(1000.0),
    )?;
    if let Some(labels) = prepared.person_mask() {
        stream.log(
            format!("{IMAGE}/mask"),
            &SegmentationImage::new(
                undistorter.labels(labels.to_vec())?,
                ImageFormat::segmentation(size, ChannelDatatype::U8),
            ),
        )?;
    }
    log_keypoints(stream, tracked.slam)?;
    log_state(stream, tracked)
}

fn log_keypoints(stream: &rerun::RecordingStream, slam: &SlamSystem) -> Result<()> {
    let keypoints = slam.last_frame_keypoints();
    let group = |keep: &dyn Fn(&crate::slam::TrackedKeypoint) -> bool, rgb: [u8; 3]| {
        let chosen: Vec<_> = keypoints.iter().filter(|k| keep(k)).collect();
        Points2D::new(chosen.iter().map(|k| [k.x, k.y]))
            .with_radii(chosen.iter().map(|k| 1.5 * 1.2f32.powi(k.level)))
            .with_colors([colour(rgb)])
    };
    stream.log(
        format!("{IMAGE}/keypoints/inliers"),
        &group(&|k| k.matched && k.inlier, INLIER),
    )?;
    stream.log(
        format!("{IMAGE}/keypoints/outliers"),
        &group(&|k| k.matched && !k.inlier, OUTLIER),
    )?;
    stream.log(
        format!("{IMAGE}/keypoints/unmatched"),
        &group(&|k| !k.matched, UNMATCHED),
    )?;
    Ok(())
}

fn log_state(stream: &rerun::RecordingStream, tracked: &TrackedFrame<'_>) -> Result<()> {
    let s = tracked.stats;
    let state = s.state.name().unwrap_or("unknown");
    let method = s.method.name().unwrap_or("unknown");
    let level = if s.state == TrackingState::Lost {
        rerun::TextLogLevel::WARN
    } else {
        rerun::TextLogLevel::INFO
    };
    stream.log(
        "tracking/log",
        &TextLog::new(format!(
            "frame {}: {state} ({method}), {} features, {} inliers{}",
            tracked.index,
            s.n_features,
            s.n_inliers,
            if s.keyframe { ", keyframe" } else { "" }
        ))
        .with_level(level),
    )?;
    stream.log(
        "tracking/features",
        &Scalars::single(f64::from(s.n_features)),
    )?;
    stream.log("tracking/inliers", &Scalars::single(f64::from(s.n_inliers)))?;
    let pixels = tracked.prepared.tracker_gray().len().max(1);
    stream.log(
        "tracking/person_share",
        &Scalars::single(tracked.prepared.person_pixels() as f64 / pixels as f64),
    )?;
    Ok(())
}

/// The map after a new keyframe: keyframe centres and map points.
pub fn log_map(stream: &rerun::RecordingStream, slam: &SlamSystem) -> Result<()> {
    let centres: Vec<[f32; 3]> = slam
        .keyframe_trajectory()
        .poses
        .iter()
        .map(|p| point(&p.position().coords))
        .collect();
    stream.log(
        "world/keyframes",
        &Points3D::new(centres.iter().copied())
            .with_radii([0.02])
            .with_colors([Color::from_rgb(250, 250, 250)]),
    )?;
    stream.log(
        "world/keyframes/path",
        &LineStrips3D::new([centres]).with_colors([Color::from_rgb(200, 200, 200)]),
    )?;
    let points = slam.map_points().context("reading the map points")?;
    stream.log(
        "world/map_points",
        &Points3D::new(points.iter().map(|p| p.position))
            .with_colors(points.iter().map(|p| {
                colour(if p.unverified {
                    UNVERIFIED_POINT
                } else {
                    VERIFIED_POINT
                })
            }))
            .with_radii([0.008]),
    )?;
    Ok(())
}

/// A camera-to-world pose as Rerun's parent-from-child transform.
pub fn transform(world_from_cam: &Pose) -> Transform3D {
    let q = world_from_cam.rotation.quaternion();
    Transform3D::from_translation_rotation(
        point(&world_from_cam.translation.vector),
        rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
    )
}

/// A position as Rerun takes it.
pub fn point(v: &nalgebra::Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}
