//! What is logged once a run has ended: the trajectories and the dense cloud.

use super::frame::point;
use crate::pipeline::RunOutput;
use anyhow::{Context, Result};
use rdh_core::Trajectory;
use rdh_eval::{align_trajectory, associate, AlignMode, AssociationOptions};
use rerun::{Color, LineStrips3D, Points3D};
use std::path::Path;

/// Static entities of the end of a run. A sequence without `groundtruth.txt` (or one whose
/// times do not meet the estimate's) simply has no ground-truth entity.
pub fn log_run_end(
    stream: &rerun::RecordingStream,
    output: &RunOutput,
    sequence: &Path,
) -> Result<()> {
    stream.log_static(
        "world/trajectory/estimate",
        &strip(&output.camera_trajectory).with_colors([Color::from_rgb(255, 170, 0)]),
    )?;
    let truth_path = sequence.join("groundtruth.txt");
    if truth_path.is_file() {
        let truth = rdh_core::tum::read_tum(&truth_path)
            .with_context(|| format!("reading {}", truth_path.display()))?;
        if let Some(moved) = truth_onto_estimate(&truth, &output.camera_trajectory) {
            stream.log_static(
                "world/trajectory/ground_truth",
                &LineStrips3D::new([moved]).with_colors([Color::from_rgb(120, 120, 255)]),
            )?;
        }
    }
    if let Some(dense) = &output.dense {
        stream.log_static(
            "world/dense_map",
            &Points3D::new(dense.cloud.xyz.iter().copied())
                .with_colors(
                    dense
                        .cloud
                        .rgb
                        .iter()
                        .map(|c| Color::from_rgb(c[0], c[1], c[2])),
                )
                .with_radii([0.006]),
        )?;
    }
    Ok(())
}

/// The ground-truth camera centres in the estimate's world: the SE(3) fit of the associated
/// poses (estimate onto truth, as `evo_ape -a` fits) applied inversely. `None` when they share
/// too few times to fit.
fn truth_onto_estimate(truth: &Trajectory, estimate: &Trajectory) -> Option<Vec<[f32; 3]>> {
    let pairs = associate(truth, estimate, &AssociationOptions::default()).ok()?;
    if pairs.len() < 3 {
        return None;
    }
    let (_, fit) = align_trajectory(&pairs.second, &pairs.first, AlignMode::Se3).ok()?;
    let estimate_from_truth = fit?.matrix().try_inverse()?;
    Some(
        truth
            .poses
            .iter()
            .map(|p| point(&estimate_from_truth.transform_point(&p.position()).coords))
            .collect(),
    )
}

fn strip(trajectory: &Trajectory) -> LineStrips3D {
    LineStrips3D::new([trajectory
        .poses
        .iter()
        .map(|p| point(&p.position().coords))
        .collect::<Vec<_>>()])
}
