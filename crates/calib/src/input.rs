//! Finding each camera's images and matching them into synchronous views.
//!
//! A camera's images are either every PNG/JPEG file of a folder (the view's name is the file
//! stem) or the files of a folder matching a pattern with one `*` in the file name, e.g.
//! `opencv-calib/left*.jpg` (the view's name is the part the `*` matched, so `left01.jpg` and
//! `right01.jpg` are the same view `01`). Views are matched by name; a view missing in some
//! cameras is kept for the others.
//!
//! Alternatively, with TUM-style lists (`timestamp path` lines, paths relative to the list's
//! folder, as in a sequence folder), each image of the reference camera is paired with the
//! nearest image of every other camera within a maximum time difference, each image used at
//! most once (`rdh_core::sequence::associate_unique`); the view's name is the reference image's
//! file stem.

use crate::error::{CalibError, Result};
use rdh_core::sequence::{associate_unique, read_list};
use std::path::{Path, PathBuf};

/// Where one camera's images are.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSource {
    /// The camera's name (`ir`, `rgb`, `thermal`, `left`, ...).
    pub name: String,
    /// A folder, or a folder and a file pattern with one `*` (`dir/left*.jpg`).
    pub path: PathBuf,
}

impl CameraSource {
    /// A source from a name and a path.
    pub fn new(name: impl Into<String>, path: impl Into<PathBuf>) -> Self {
        CameraSource {
            name: name.into(),
            path: path.into(),
        }
    }
}

/// The synchronous views of a set of cameras.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewSet {
    /// The views' names, in order.
    pub names: Vec<String>,
    /// Per camera (in the order given; the first is the reference): its name and, per view,
    /// its image if it has one.
    pub cameras: Vec<(String, Vec<Option<PathBuf>>)>,
}

fn is_image(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        .unwrap_or(false)
}

/// Split a source path into its folder and optional (prefix, suffix) pattern.
fn split_pattern(path: &Path) -> (PathBuf, Option<(String, String)>) {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    match name.split_once('*') {
        Some((prefix, suffix)) => {
            let dir = path
                .parent()
                .filter(|p| !p.as_os_str().is_empty())
                .map(Path::to_path_buf)
                .unwrap_or_else(|| PathBuf::from("."));
            (dir, Some((prefix.to_string(), suffix.to_string())))
        }
        None => (path.to_path_buf(), None),
    }
}

/// Order view names naturally: numbers by value, then text.
fn natural_key(name: &str) -> (u8, u64, String) {
    match name.parse::<u64>() {
        Ok(n) => (0, n, name.to_string()),
        Err(_) => (1, 0, name.to_string()),
    }
}

/// The images of one camera as (view name, path), sorted by view name.
pub fn list_images(source: &CameraSource) -> Result<Vec<(String, PathBuf)>> {
    let (dir, pattern) = split_pattern(&source.path);
    if !dir.is_dir() {
        return Err(CalibError::MissingModality {
            camera: source.name.clone(),
            path: dir,
        });
    }
    let entries = std::fs::read_dir(&dir).map_err(|e| CalibError::io(&dir, e))?;
    let mut images = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| CalibError::io(&dir, e))?.path();
        if !path.is_file() || !is_image(&path) {
            continue;
        }
        let Some(file) = path.file_name().and_then(|n| n.to_str()) else {
            continue;
        };
        let key = match &pattern {
            Some((prefix, suffix)) => {
                if file.len() < prefix.len() + suffix.len() {
                    continue;
                }
                match file
                    .strip_prefix(prefix.as_str())
                    .and_then(|rest| rest.strip_suffix(suffix.as_str()))
                {
                    Some(key) => key.to_string(),
                    None => continue,
                }
            }
            None => match path.file_stem().and_then(|s| s.to_str()) {
                Some(stem) => stem.to_string(),
                None => continue,
            },
        };
        images.push((key, path));
    }
    if images.is_empty() {
        return Err(CalibError::NoImages {
            camera: source.name.clone(),
            path: source.path.clone(),
        });
    }
    images.sort_by_key(|a| natural_key(&a.0));
    if let Some(w) = images.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(CalibError::Invalid(format!(
            "{}: {} and {} are both view `{}`",
            source.name,
            w[0].1.display(),
            w[1].1.display(),
            w[0].0
        )));
    }
    Ok(images)
}

/// Match the cameras' images by view name. The first camera is the reference; every other
/// camera must share at least one view with it.
pub fn match_by_name(sources: &[CameraSource]) -> Result<ViewSet> {
    if sources.is_empty() {
        return Err(CalibError::Invalid("no cameras given".into()));
    }
    let lists = sources
        .iter()
        .map(list_images)
        .collect::<Result<Vec<_>>>()?;
    let mut names: Vec<String> = lists
        .iter()
        .flat_map(|l| l.iter().map(|(k, _)| k.clone()))
        .collect();
    names.sort_by_key(|a| natural_key(a));
    names.dedup();
    let cameras: Vec<(String, Vec<Option<PathBuf>>)> = sources
        .iter()
        .zip(&lists)
        .map(|(s, list)| {
            let files = names
                .iter()
                .map(|n| list.iter().find(|(k, _)| k == n).map(|(_, p)| p.clone()))
                .collect();
            (s.name.clone(), files)
        })
        .collect();
    for (source, (_, files)) in sources.iter().zip(&cameras).skip(1) {
        let shared = files
            .iter()
            .zip(&cameras[0].1)
            .filter(|(a, b)| a.is_some() && b.is_some())
            .count();
        if shared == 0 {
            return Err(CalibError::NoCommonViews(format!(
                "no image name of {} ({}) matches one of {} ({})",
                source.name,
                source.path.display(),
                sources[0].name,
                sources[0].path.display()
            )));
        }
    }
    Ok(ViewSet { names, cameras })
}

/// Match the cameras' images by the timestamps of their lists (`(camera name, list file)`, the
/// first is the reference), within `max_diff` seconds.
pub fn match_by_lists(lists: &[(String, PathBuf)], max_diff: f64) -> Result<ViewSet> {
    if lists.is_empty() {
        return Err(CalibError::Invalid("no cameras given".into()));
    }
    let mut entries = Vec::new();
    for (name, list) in lists {
        if !list.is_file() {
            return Err(CalibError::MissingModality {
                camera: name.clone(),
                path: list.clone(),
            });
        }
        let root = list.parent().unwrap_or(Path::new("."));
        let e = read_list(list, root)?;
        if e.is_empty() {
            return Err(CalibError::NoImages {
                camera: name.clone(),
                path: list.clone(),
            });
        }
        entries.push(e);
    }
    let stamps = |i: usize| entries[i].iter().map(|e| e.timestamp).collect::<Vec<_>>();
    let reference = &entries[0];
    let names: Vec<String> = reference
        .iter()
        .map(|e| {
            e.path
                .file_stem()
                .and_then(|s| s.to_str())
                .map(str::to_string)
                .unwrap_or_else(|| format!("{:.6}", e.timestamp))
        })
        .collect();
    let mut cameras = vec![(
        lists[0].0.clone(),
        reference.iter().map(|e| Some(e.path.clone())).collect(),
    )];
    for (i, (name, list)) in lists.iter().enumerate().skip(1) {
        let mut files = vec![None; reference.len()];
        for (r, o) in associate_unique(&stamps(0), &stamps(i), max_diff) {
            files[r] = Some(entries[i][o].path.clone());
        }
        if files.iter().all(Option::is_none) {
            return Err(CalibError::NoCommonViews(format!(
                "no image of {name} ({}) is within {max_diff} s of one of {} ({})",
                list.display(),
                lists[0].0,
                lists[0].1.display()
            )));
        }
        cameras.push((name.clone(), files));
    }
    Ok(ViewSet { names, cameras })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(dir: &Path, name: &str) {
        std::fs::write(dir.join(name), b"x").unwrap();
    }

    #[test]
    fn patterns_match_left_and_right_by_number() {
        let dir = tempfile::tempdir().unwrap();
        for n in [
            "left01.jpg",
            "left02.jpg",
            "left10.jpg",
            "right01.jpg",
            "right10.jpg",
        ] {
            touch(dir.path(), n);
        }
        touch(dir.path(), "notes.txt");
        let set = match_by_name(&[
            CameraSource::new("left", dir.path().join("left*.jpg")),
            CameraSource::new("right", dir.path().join("right*.jpg")),
        ])
        .unwrap();
        assert_eq!(set.names, vec!["01", "02", "10"]);
        assert!(set.cameras[1].1[1].is_none());
        assert!(set.cameras[1].1[2]
            .as_ref()
            .unwrap()
            .ends_with("right10.jpg"));
    }

    #[test]
    fn folders_match_by_stem_and_missing_things_are_named() {
        let dir = tempfile::tempdir().unwrap();
        for sub in ["ir", "rgb"] {
            std::fs::create_dir(dir.path().join(sub)).unwrap();
            touch(&dir.path().join(sub), "000.png");
            touch(&dir.path().join(sub), "001.png");
        }
        let set = match_by_name(&[
            CameraSource::new("ir", dir.path().join("ir")),
            CameraSource::new("rgb", dir.path().join("rgb")),
        ])
        .unwrap();
        assert_eq!(set.names.len(), 2);
        let e = match_by_name(&[
            CameraSource::new("ir", dir.path().join("ir")),
            CameraSource::new("thermal", dir.path().join("thermal")),
        ])
        .unwrap_err()
        .to_string();
        assert!(
            e.starts_with("thermal: image folder") && e.ends_with("does not exist"),
            "{e}"
        );
        std::fs::create_dir(dir.path().join("empty")).unwrap();
        let e = list_images(&CameraSource::new("thermal", dir.path().join("empty")))
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("thermal: no images in"), "{e}");
        std::fs::create_dir(dir.path().join("other")).unwrap();
        touch(&dir.path().join("other"), "a.png");
        let e = match_by_name(&[
            CameraSource::new("ir", dir.path().join("ir")),
            CameraSource::new("rgb", dir.path().join("other")),
        ])
        .unwrap_err()
        .to_string();
        assert!(e.contains("no image name of rgb"), "{e}");
    }

    #[test]
    fn lists_match_by_nearest_timestamp() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("ir.txt"),
            "# ir\n1.00 ir/a.png\n2.00 ir/b.png\n",
        )
        .unwrap();
        std::fs::write(
            dir.path().join("rgb.txt"),
            "1.004 rgb/x.png\n2.5 rgb/y.png\n",
        )
        .unwrap();
        let set = match_by_lists(
            &[
                ("ir".into(), dir.path().join("ir.txt")),
                ("rgb".into(), dir.path().join("rgb.txt")),
            ],
            0.02,
        )
        .unwrap();
        assert_eq!(set.names, vec!["a", "b"]);
        assert!(set.cameras[1].1[0].as_ref().unwrap().ends_with("rgb/x.png"));
        assert!(set.cameras[1].1[1].is_none());
    }
}
