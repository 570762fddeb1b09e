//! The trajectory file formats rdhslam reads and writes, and how a file's format is told:
//! TUM ([`crate::tum`]), KITTI ([`crate::kitti`]) and EuRoC ([`crate::euroc`]).

use crate::error::{CoreError, Result};
use crate::kitti::{read_kitti, write_kitti, KittiTimes};
use crate::pose::Trajectory;
use std::path::{Path, PathBuf};

/// A trajectory file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrajectoryFormat {
    /// `timestamp tx ty tz qx qy qz qw` lines.
    Tum,
    /// 12 numbers per line (row-major 3x4 `[R|t]`) plus a times file.
    Kitti,
    /// `timestamp [ns],px,py,pz,qw,qx,qy,qz` CSV.
    Euroc,
}

impl TrajectoryFormat {
    /// The format's name as the command line spells it.
    pub fn name(self) -> &'static str {
        match self {
            TrajectoryFormat::Tum => "tum",
            TrajectoryFormat::Kitti => "kitti",
            TrajectoryFormat::Euroc => "euroc",
        }
    }

    /// Where a trajectory written as TUM at `tum_path` is also written in this format:
    /// `CameraTrajectory.txt` -> `CameraTrajectory.kitti.txt` / `CameraTrajectory.euroc.csv`.
    pub fn beside(self, tum_path: &Path) -> PathBuf {
        let stem = tum_path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        match self {
            TrajectoryFormat::Tum => tum_path.to_path_buf(),
            TrajectoryFormat::Kitti => tum_path.with_file_name(format!("{stem}.kitti.txt")),
            TrajectoryFormat::Euroc => tum_path.with_file_name(format!("{stem}.euroc.csv")),
        }
    }
}

/// The format of the file at `path`, from its name where that says (`.csv`: EuRoC; `.kitti`
/// or `.kitti.txt`: KITTI), else from its first data line (comma-separated with at least 8
/// fields: EuRoC; 12 numbers: KITTI; 8 numbers: TUM).
pub fn detect_format(path: &Path) -> Result<TrajectoryFormat> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if name.ends_with(".csv") {
        return Ok(TrajectoryFormat::Euroc);
    }
    if name.ends_with(".kitti") || name.ends_with(".kitti.txt") {
        return Ok(TrajectoryFormat::Kitti);
    }
    let text = std::fs::read_to_string(path).map_err(|e| CoreError::io(path, e))?;
    let first = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .find(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((line, content)) = first else {
        return Err(CoreError::Sequence {
            path: path.to_path_buf(),
            message: "has no pose line to tell its format by: name the format".into(),
        });
    };
    let commas = content.split(',').count();
    let words = content.split_whitespace().count();
    match (commas, words) {
        (c, 1) if c >= 8 => Ok(TrajectoryFormat::Euroc),
        (1, 12) => Ok(TrajectoryFormat::Kitti),
        (1, 8) => Ok(TrajectoryFormat::Tum),
        _ => Err(CoreError::Parse {
            path: path.to_path_buf(),
            line,
            message: format!(
                "cannot tell the trajectory format ({commas} comma-separated, {words} \
                 space-separated fields; TUM has 8, KITTI 12, EuRoC at least 8 with commas): \
                 name the format"
            ),
        }),
    }
}

/// Read a trajectory in `format`; `times` says where a KITTI file's times come from.
pub fn read_trajectory(
    path: &Path,
    format: TrajectoryFormat,
    times: KittiTimes<'_>,
) -> Result<Trajectory> {
    match format {
        TrajectoryFormat::Tum => crate::tum::read_tum(path),
        TrajectoryFormat::Kitti => read_kitti(path, times),
        TrajectoryFormat::Euroc => crate::euroc::read_euroc(path),
    }
}

/// Write a trajectory atomically in `format`; returns every file written (KITTI: the poses and
/// their times file).
pub fn write_trajectory(
    path: &Path,
    trajectory: &Trajectory,
    format: TrajectoryFormat,
) -> Result<Vec<PathBuf>> {
    match format {
        TrajectoryFormat::Tum => crate::tum::write_tum(path, trajectory)?,
        TrajectoryFormat::Kitti => {
            let times = write_kitti(path, trajectory)?;
            return Ok(vec![path.to_path_buf(), times]);
        }
        TrajectoryFormat::Euroc => crate::euroc::write_euroc(path, trajectory)?,
    }
    Ok(vec![path.to_path_buf()])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_are_told_by_name_then_content() {
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let tum = write("a.txt", "# c\n1 0 0 0 0 0 0 1\n");
        let kitti = write("b.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n");
        let euroc = write("c.txt", "#h\n1,0,0,0,1,0,0,0\n");
        let named = write("d.csv", "");
        let kitti_named = write("e.kitti", "");
        let odd = write("f.txt", "1 2 3\n");
        let empty = write("g.txt", "# only\n");
        assert_eq!(detect_format(&tum).unwrap(), TrajectoryFormat::Tum);
        assert_eq!(detect_format(&kitti).unwrap(), TrajectoryFormat::Kitti);
        assert_eq!(detect_format(&euroc).unwrap(), TrajectoryFormat::Euroc);
        assert_eq!(detect_format(&named).unwrap(), TrajectoryFormat::Euroc);
        assert_eq!(
            detect_format(&kitti_named).unwrap(),
            TrajectoryFormat::Kitti
        );
        let e = detect_format(&odd).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}:1: cannot tell", odd.display())),
            "{e}"
        );
        let e = detect_format(&empty).unwrap_err().to_string();
        assert!(e.contains("no pose line"), "{e}");
    }

    #[test]
    fn files_beside_a_tum_trajectory() {
        let p = Path::new("out/CameraTrajectory.txt");
        assert_eq!(
            TrajectoryFormat::Kitti.beside(p),
            Path::new("out/CameraTrajectory.kitti.txt")
        );
        assert_eq!(
            TrajectoryFormat::Euroc.beside(p),
            Path::new("out/CameraTrajectory.euroc.csv")
        );
        assert_eq!(TrajectoryFormat::Tum.beside(p), p);
        assert_eq!(
            crate::kitti::times_path(&TrajectoryFormat::Kitti.beside(p)),
            Path::new("out/CameraTrajectory.kitti.times.txt")
        );
    }
}
