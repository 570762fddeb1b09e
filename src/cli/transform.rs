//! `rdhslam transform`: change the world frame of a trajectory.

use anyhow::{bail, Context, Result};
use clap::Args;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rdh_core::tum::{read_tum, write_tum};
use std::path::PathBuf;

/// Arguments of `rdhslam transform`.
#[derive(Debug, Args)]
pub struct TransformArgs {
    /// Input trajectory (TUM).
    pub input: PathBuf,
    /// Output trajectory (TUM), written atomically.
    pub output: PathBuf,
    /// Translation of the transform, metres, as `x,y,z`.
    #[arg(
        long,
        value_name = "X,Y,Z",
        default_value = "0,0,0",
        allow_hyphen_values = true
    )]
    pub translation: String,
    /// Rotation of the transform as roll, pitch, yaw in degrees (about x, then y, then z:
    /// R = Rz(yaw) Ry(pitch) Rx(roll)), as `roll,pitch,yaw`.
    #[arg(
        long,
        value_name = "R,P,Y",
        default_value = "0,0,0",
        allow_hyphen_values = true
    )]
    pub rotation_deg: String,
    /// Seconds added to every timestamp.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub time_offset: f64,
}

fn triple(text: &str, flag: &str) -> Result<Vector3<f64>> {
    let values: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .with_context(|| format!("{flag} `{text}`: expected three numbers `a,b,c`"))?;
    if values.len() != 3 || values.iter().any(|v| !v.is_finite()) {
        bail!("{flag} `{text}`: expected three finite numbers `a,b,c`");
    }
    Ok(Vector3::new(values[0], values[1], values[2]))
}

/// The transform `new_world_from_world` the arguments describe.
pub fn transform_of(args: &TransformArgs) -> Result<Isometry3<f64>> {
    let t = triple(&args.translation, "--translation")?;
    let r = triple(&args.rotation_deg, "--rotation-deg")?.map(f64::to_radians);
    Ok(Isometry3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_euler_angles(r.x, r.y, r.z),
    ))
}

/// Run `rdhslam transform`.
pub fn run(args: &TransformArgs, quiet: bool) -> Result<()> {
    let new_world_from_world = transform_of(args)?;
    let input = read_tum(&args.input)?;
    let mut output = input.transformed(&new_world_from_world);
    for pose in &mut output.poses {
        pose.timestamp += args.time_offset;
    }
    write_tum(&args.output, &output)?;
    if !quiet {
        println!("wrote {} poses to {}", output.len(), args.output.display());
    }
    Ok(())
}
