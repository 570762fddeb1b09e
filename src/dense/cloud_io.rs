//! Writers for the dense map's coloured point cloud: PLY (binary little-endian, `x y z` float and
//! `red green blue` uchar per vertex, what MeshLab, CloudCompare and PCL's `pcl_ply2pcd` read) and
//! PCD v0.7 (binary, `x y z rgb` with the colour packed into a float the PCL way:
//! `rgb = f32::from_bits(r << 16 | g << 8 | b)`). Both are written to a temporary name and renamed
//! (`rdh_core::atomic`), so an interrupted run never leaves a half-written file.

use super::ColoredCloud;
use anyhow::{ensure, Result};
use rdh_core::atomic::write_atomic_with;
use std::io::{BufWriter, Write};
use std::path::Path;

fn check(cloud: &ColoredCloud) -> Result<()> {
    ensure!(
        cloud.xyz.len() == cloud.rgb.len(),
        "cloud has {} positions but {} colours",
        cloud.xyz.len(),
        cloud.rgb.len()
    );
    Ok(())
}

/// The PLY header for `n` vertices.
pub fn ply_header(n: usize) -> String {
    format!(
        "ply\nformat binary_little_endian 1.0\ncomment rdhslam dense map (metres)\n\
         element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
    )
}

/// Write `cloud` as a binary little-endian PLY, atomically.
pub fn write_ply(path: &Path, cloud: &ColoredCloud) -> Result<()> {
    check(cloud)?;
    write_atomic_with(path, |file| {
        let mut w = BufWriter::with_capacity(1 << 20, file);
        w.write_all(ply_header(cloud.len()).as_bytes())?;
        for (p, c) in cloud.xyz.iter().zip(&cloud.rgb) {
            for v in p {
                w.write_all(&v.to_le_bytes())?;
            }
            w.write_all(c)?;
        }
        w.flush()
    })?;
    Ok(())
}

/// The PCD v0.7 header for `n` points (binary data follows).
pub fn pcd_header(n: usize) -> String {
    format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z rgb\n\
         SIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH {n}\nHEIGHT 1\n\
         VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n"
    )
}

/// The PCL packing of a colour into a float's bits.
pub fn pack_rgb(c: [u8; 3]) -> f32 {
    f32::from_bits((u32::from(c[0]) << 16) | (u32::from(c[1]) << 8) | u32::from(c[2]))
}

/// Write `cloud` as a binary PCD v0.7 (`x y z rgb`), atomically.
pub fn write_pcd(path: &Path, cloud: &ColoredCloud) -> Result<()> {
    check(cloud)?;
    write_atomic_with(path, |file| {
        let mut w = BufWriter::with_capacity(1 << 20, file);
        w.write_all(pcd_header(cloud.len()).as_bytes())?;
        for (p, c) in cloud.xyz.iter().zip(&cloud.rgb) {
            for v in p {
                w.write_all(&v.to_le_bytes())?;
            }
            w.write_all(&pack_rgb(*c).to_bits().to_le_bytes())?;
        }
        w.flush()
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn cloud() -> ColoredCloud {
        let mut c = ColoredCloud::new();
        c.push([1.0, -2.0, 3.5], [10, 20, 30]);
        c.push([0.25, 0.5, -0.75], [255, 0, 128]);
        c
    }

    #[test]
    fn ply_is_header_then_15_bytes_a_vertex() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.ply");
        write_ply(&path, &cloud()).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let header = ply_header(2);
        assert!(bytes.starts_with(header.as_bytes()));
        let body = &bytes[header.len()..];
        assert_eq!(body.len(), 2 * 15);
        assert_eq!(f32::from_le_bytes(body[4..8].try_into().unwrap()), -2.0);
        assert_eq!(&body[12..15], &[10, 20, 30]);
        assert_eq!(f32::from_le_bytes(body[15..19].try_into().unwrap()), 0.25);
    }

    #[test]
    fn pcd_packs_colour_like_pcl() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.pcd");
        write_pcd(&path, &cloud()).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let header = pcd_header(2);
        assert!(bytes.starts_with(header.as_bytes()));
        let body = &bytes[header.len()..];
        assert_eq!(body.len(), 2 * 16);
        let rgb = u32::from_le_bytes(body[28..32].try_into().unwrap());
        assert_eq!(rgb, 0x00ff_0080);
    }

    #[test]
    fn mismatched_cloud_is_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let mut c = cloud();
        c.rgb.pop();
        assert!(write_ply(&dir.path().join("b.ply"), &c).is_err());
        assert!(!dir.path().join("b.ply").exists());
    }
}
