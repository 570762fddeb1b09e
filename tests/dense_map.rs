//! The dense map end to end (`rdhslam run` on a synthetic crowded sequence): the thermal mask
//! keeps people out of the map (ghosts: map points near the true bodies in `people.jsonl` and
//! off the true static surface),
//! the written files are what run.json says, and OctoMap reads the `.ot`/`.bt` back.
//!
//! Map points are compared in the ground-truth world: the SLAM world (the first keyframe's camera)
//! is moved there with the first keyframe's true pose.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{rdhslam, run_json, synth, BIN};
use nalgebra::Point3;
use rdh_synth::people::PartShape;
use rdhslam::core::sequence::{read_depth_png, read_gray_png};
use rdhslam::core::tum::read_tum;
use rdhslam::core::Rig;
use rdhslam::eval::Alignment;
use rdhslam::pipeline::undistort::Undistorter;
use rdhslam::slam::read_octomap_info;
use std::collections::{HashMap, HashSet};
use std::path::Path;
use std::process::Command;

/// The header (up to and including `end` line) and the body of a binary point file.
fn split_header<'a>(bytes: &'a [u8], end: &str) -> (String, &'a [u8]) {
    let text = String::from_utf8_lossy(&bytes[..bytes.len().min(4096)]).into_owned();
    let pos = text.find(end).expect("header end") + end.len();
    (text[..pos].to_owned(), &bytes[pos..])
}

fn header_value(header: &str, key: &str) -> String {
    header
        .lines()
        .find_map(|l| l.strip_prefix(key))
        .unwrap_or_else(|| panic!("no {key:?} in header"))
        .trim()
        .to_owned()
}

/// The points of a binary PLY written by the pipeline, checked against its header.
fn read_ply(path: &Path) -> Vec<[f32; 3]> {
    let bytes = std::fs::read(path).unwrap();
    let (header, body) = split_header(&bytes, "end_header\n");
    assert!(header.starts_with("ply\nformat binary_little_endian 1.0\n"));
    for p in [
        "float x",
        "float y",
        "float z",
        "uchar red",
        "uchar green",
        "uchar blue",
    ] {
        assert!(header.contains(&format!("property {p}\n")), "{header}");
    }
    let n: usize = header_value(&header, "element vertex").parse().unwrap();
    assert_eq!(body.len(), n * 15, "PLY body size");
    body.chunks_exact(15)
        .map(|c| {
            let f = |i: usize| f32::from_le_bytes(c[4 * i..4 * i + 4].try_into().unwrap());
            [f(0), f(1), f(2)]
        })
        .collect()
}

/// Point count of a binary PCD, checked against its header and size.
fn pcd_points(path: &Path) -> usize {
    let bytes = std::fs::read(path).unwrap();
    let (header, body) = split_header(&bytes, "DATA binary\n");
    assert_eq!(header_value(&header, "VERSION"), "0.7");
    assert_eq!(header_value(&header, "FIELDS"), "x y z rgb");
    assert_eq!(header_value(&header, "SIZE"), "4 4 4 4");
    assert_eq!(header_value(&header, "TYPE"), "F F F F");
    let n: usize = header_value(&header, "POINTS").parse().unwrap();
    assert_eq!(header_value(&header, "WIDTH").parse::<usize>().unwrap(), n);
    assert_eq!(body.len(), n * 16, "PCD body size");
    n
}

/// SLAM world -> ground-truth world: the first keyframe's true pose times its SLAM pose
/// inverted (Umeyama on the keyframe positions is degenerate on a short, nearly straight path:
/// the rotation about the direction of travel is free).
fn slam_to_truth(seq: &Path, out: &Path) -> Alignment {
    let gt = read_tum(&seq.join("groundtruth.txt")).unwrap();
    let kf = read_tum(&out.join("KeyFrameTrajectory.txt")).unwrap();
    let first = &kf.poses[0];
    let g = gt
        .poses
        .iter()
        .find(|g| (g.timestamp - first.timestamp).abs() < 1e-4)
        .expect("keyframe stamp in the ground truth");
    Alignment::from_pose(&(g.world_from_cam * first.world_from_cam.inverse()))
}

/// Bodies of every person at every frame, each with a box grown by `margin` for a quick reject.
struct Bodies {
    people: Vec<([f64; 3], [f64; 3], rdh_synth::PersonGeometry)>,
}

impl Bodies {
    fn read(seq: &Path, margin: f64) -> Self {
        let frames = rdh_synth::read_people_jsonl(&seq.join("people.jsonl")).unwrap();
        let mut people = Vec::new();
        for f in frames {
            for p in f.people {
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
                people.push((lo, hi, p));
            }
        }
        Bodies { people }
    }

    /// Whether `p` is within `d` of any body at any frame (`d` <= the box margin).
    fn near(&self, p: &Point3<f64>, d: f64) -> bool {
        self.people.iter().any(|(lo, hi, person)| {
            (0..3).all(|i| p[i] >= lo[i] && p[i] <= hi[i]) && person.distance(p) <= d
        })
    }
}

/// Points hashed into cubic cells, for "is there a point within `d`" queries (`d` <= the cell).
struct PointGrid {
    cell: f64,
    cells: HashMap<(i64, i64, i64), Vec<Point3<f64>>>,
}

impl PointGrid {
    fn key(p: &Point3<f64>, s: f64) -> (i64, i64, i64) {
        (
            (p.x / s).floor() as i64,
            (p.y / s).floor() as i64,
            (p.z / s).floor() as i64,
        )
    }

    fn new(points: impl IntoIterator<Item = Point3<f64>>, cell: f64) -> Self {
        let mut cells: HashMap<_, Vec<_>> = HashMap::new();
        for p in points {
            cells.entry(Self::key(&p, cell)).or_default().push(p);
        }
        PointGrid { cell, cells }
    }

    fn near(&self, p: &Point3<f64>, d: f64) -> bool {
        let (a, b, c) = Self::key(p, self.cell);
        (-1..=1).any(|i| {
            (-1..=1).any(|j| {
                (-1..=1).any(|k| {
                    self.cells
                        .get(&(a + i, b + j, c + k))
                        .is_some_and(|q| q.iter().any(|q| (q - p).norm() <= d))
                })
            })
        })
    }
}

/// The map's points moved to the true world.
fn map_in_truth(map: &[[f32; 3]], align: &Alignment) -> Vec<Point3<f64>> {
    map.iter()
        .map(|p| {
            align.transform_point(&Point3::new(
                f64::from(p[0]),
                f64::from(p[1]),
                f64::from(p[2]),
            ))
        })
        .collect()
}

/// The true static surface in the true world: noise-free depth without the true person pixels
/// (0.5–4.5 m, every `step`th pixel and row) of the frames whose timestamp `keep` accepts, one
/// sample per 1 cm cell.
fn true_static_surface(seq: &Path, step: usize, keep: impl Fn(f64) -> bool) -> Vec<Point3<f64>> {
    let rig = Rig::read(&seq.join("calibration.yaml")).unwrap();
    let undistorter = Undistorter::new(&rig.depth).unwrap();
    let (w, h) = (rig.depth.width, rig.depth.height);
    let gt = read_tum(&seq.join("groundtruth.txt")).unwrap();
    let truth_lines = std::fs::read_to_string(seq.join("truth.txt")).unwrap();
    let mut seen = HashSet::new();
    let mut points = Vec::new();
    for line in truth_lines.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = line.split_whitespace().collect();
        let t: f64 = f[0].parse().unwrap();
        if !keep(t) {
            continue;
        }
        let pose = gt
            .poses
            .iter()
            .find(|g| (g.timestamp - t).abs() < 1e-4)
            .unwrap()
            .world_from_cam;
        let mask = read_gray_png(&seq.join(f[1])).unwrap().data;
        let depth = read_depth_png(&seq.join(f[2])).unwrap();
        let depth: Vec<f32> = depth.data.iter().map(|&d| f32::from(d) * 1e-3).collect();
        let depth = undistorter.depth(depth).unwrap();
        let mask = undistorter.labels(mask).unwrap();
        for v in (0..h).step_by(step) {
            for u in (0..w).step_by(step) {
                let i = v * w + u;
                let z = f64::from(depth[i]);
                if !(0.5..=4.5).contains(&z) || mask[i] != 0 {
                    continue;
                }
                let p_in_cam = Point3::new(
                    (u as f64 - rig.depth.cx) / rig.depth.fx * z,
                    (v as f64 - rig.depth.cy) / rig.depth.fy * z,
                    z,
                );
                let p = pose * p_in_cam;
                if seen.insert(PointGrid::key(&p, 0.01)) {
                    points.push(p);
                }
            }
        }
    }
    points
}

/// Ghost shares of the map (in the true world): (points within 5 cm of a body at any frame, as
/// the issue words it; those of them also farther than 3 cm from the true static surface seen
/// at any frame, i.e. not the floor under a walker's feet or a wall beside them).
fn ghost_shares(bodies: &Bodies, map: &[Point3<f64>], surface: &PointGrid) -> (f64, f64) {
    let near_body: Vec<&Point3<f64>> = map.iter().filter(|p| bodies.near(p, 0.05)).collect();
    let off_surface = near_body.iter().filter(|p| !surface.near(p, 0.03)).count();
    let n = map.len().max(1) as f64;
    (near_body.len() as f64 / n, off_surface as f64 / n)
}

/// Share of the true static surface seen at the keyframes (every 4th pixel, one sample per
/// 1 cm cell) with a map point within 3 cm.
fn completeness(seq: &Path, out: &Path, map: &PointGrid) -> f64 {
    let kf = read_tum(&out.join("KeyFrameTrajectory.txt")).unwrap();
    let at_keyframe = |t: f64| kf.poses.iter().any(|k| (k.timestamp - t).abs() < 1e-4);
    let surface = true_static_surface(seq, 4, at_keyframe);
    let covered = surface.iter().filter(|p| map.near(p, 0.03)).count();
    covered as f64 / surface.len().max(1) as f64
}

/// Files agree with run.json and read back; returns the PLY points.
fn check_files(out: &Path) -> Vec<[f32; 3]> {
    let j = run_json(out);
    let stats = &j["dense"]["stats"];
    let n = stats["points_voxel"].as_u64().unwrap() as usize;
    let ply = read_ply(&out.join("map.ply"));
    assert_eq!(ply.len(), n, "PLY points vs run.json");
    assert_eq!(
        pcd_points(&out.join("map.pcd")),
        n,
        "PCD points vs run.json"
    );
    for f in stats["files"].as_array().unwrap() {
        let size = std::fs::metadata(out.join(f["name"].as_str().unwrap()))
            .unwrap()
            .len();
        assert_eq!(f["bytes"].as_u64().unwrap(), size, "{f}");
    }
    let ot = read_octomap_info(&out.join("map.ot")).unwrap();
    let bt = read_octomap_info(&out.join("map.bt")).unwrap();
    assert_eq!(ot.tree_type, "ColorOcTree");
    assert_eq!(bt.tree_type, "OcTree");
    assert!((ot.resolution - 0.015).abs() < 1e-9 && (bt.resolution - 0.015).abs() < 1e-9);
    assert_eq!(
        ot.occupied_voxels,
        stats["octomap_occupied_voxels"].as_u64().unwrap()
    );
    assert_eq!(
        bt.occupied_voxels, ot.occupied_voxels,
        ".bt keeps the occupancy"
    );
    // Point insertion: one hit per voxel-filtered point, and VoxelGrid (1.5 cm, aligned to
    // multiples of 1.5 cm like the octree) gives at most one point per voxel.
    assert!(ot.occupied_voxels > 0 && ot.occupied_voxels as usize <= n);
    assert!(
        ot.occupied_voxels as f64 >= 0.95 * n as f64,
        "{} occupied voxels for {n} points",
        ot.occupied_voxels
    );
    assert!(ot.colored_leaves > 0);
    octomap_tools_read(out, ot.occupied_voxels);
    ply
}

/// OctoMap's own command-line tools (Debian's octomap-tools, installed by scripts/setup) read
/// the files: `convert_octree` loads map.ot as a ColorOcTree and writes it as a .bt with the
/// same occupancy, and `bt2vrml` loads map.bt.
fn octomap_tools_read(out: &Path, occupied_voxels: u64) {
    let tool = |name: &str, args: &[&Path]| {
        let run = Command::new(name).args(args).output().unwrap_or_else(|e| {
            panic!("{name} (Debian package octomap-tools, see scripts/setup): {e}")
        });
        let text = String::from_utf8_lossy(&run.stdout).into_owned()
            + &String::from_utf8_lossy(&run.stderr);
        assert!(
            run.status.success() && !text.contains("ERROR"),
            "{name}: {text}"
        );
        text
    };
    let converted = out.join("converted_by_octomap_tools.bt");
    let text = tool("convert_octree", &[&out.join("map.ot"), &converted]);
    assert!(text.contains("octree type ColorOcTree"), "{text}");
    let back = read_octomap_info(&converted).unwrap();
    assert_eq!(back.tree_type, "OcTree");
    assert_eq!(
        back.occupied_voxels, occupied_voxels,
        "convert_octree keeps the occupancy"
    );
    std::fs::remove_file(&converted).unwrap();
    tool("bt2vrml", &[&out.join("map.bt")]);
    let vrml = out.join("map.bt.wrl");
    assert!(
        std::fs::metadata(&vrml).unwrap().len() > 1000,
        "bt2vrml wrote {vrml:?}"
    );
    std::fs::remove_file(&vrml).unwrap();
}

#[test]
fn thermal_mask_keeps_people_out_of_the_dense_map() {
    // People walking 1-2 m from the camera; the wide-thermal rig sees all of them (with the
    // paper's narrow thermal view, people outside it are "unknown" and enter the map).
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("crowded");
    let s = seq.to_str().unwrap();
    synth(&seq, "crowded", 60, &["--rig", "wide_thermal"]);
    let masked = dir.path().join("masked");
    let plain = dir.path().join("plain");
    rdhslam(&["run", s, masked.to_str().unwrap(), "--deterministic", "-q"]);
    rdhslam(&[
        "run",
        s,
        plain.to_str().unwrap(),
        "--deterministic",
        "--no-thermal-mask",
        "-q",
    ]);

    let bodies = Bodies::read(&seq, 0.05);
    let surface = PointGrid::new(true_static_surface(&seq, 2, |_| true), 0.03);
    let mut shares = Vec::new();
    for (name, out) in [("thermal mask", &masked), ("no mask", &plain)] {
        let ply = check_files(out);
        let align = slam_to_truth(&seq, out);
        let map = map_in_truth(&ply, &align);
        let (near_body, ghost) = ghost_shares(&bodies, &map, &surface);
        let complete = completeness(&seq, out, &PointGrid::new(map.iter().copied(), 0.03));
        let j = run_json(out);
        let st = &j["dense"]["stats"];
        println!(
            "{name}: {} keyframes; points {} -> {} (statistical) -> {} (voxel); \
             within 5 cm of a body {:.3}%, of them off the true static surface (ghosts) {:.3}%; \
             completeness {:.1}%; ms statistical {:.0} voxel {:.0} octomap {:.0}; files {}",
            st["keyframes_used"],
            st["points_stitched"],
            st["points_statistical"],
            st["points_voxel"],
            near_body * 100.0,
            ghost * 100.0,
            complete * 100.0,
            st["ms_statistical"].as_f64().unwrap(),
            st["ms_voxel"].as_f64().unwrap(),
            st["ms_octomap"].as_f64().unwrap(),
            st["files"]
        );
        assert_eq!(st["keyframes_missing"], 0);
        assert!(complete > 0.5, "{name}: completeness {complete}");
        shares.push(ghost);
    }
    let (with_mask, without) = (shares[0], shares[1]);
    assert!(with_mask <= 0.005, "ghost share {with_mask} with the mask");
    assert!(
        without >= 10.0 * with_mask,
        "ghost share {with_mask} with the mask, {without} without"
    );

    // `rdhslam map` rebuilds the run's map from its keyframes: with the run's parameters the
    // same bytes, with a coarser voxel filter fewer points.
    let rebuilt = dir.path().join("rebuilt");
    let m = masked.to_str().unwrap();
    rdhslam(&["map", m, "--out", rebuilt.to_str().unwrap(), "-q"]);
    assert_eq!(
        std::fs::read(rebuilt.join("map.ply")).unwrap(),
        std::fs::read(masked.join("map.ply")).unwrap(),
        "rebuilt map.ply differs from the run's"
    );
    let coarse = dir.path().join("coarse");
    rdhslam(&[
        "map",
        m,
        "--out",
        coarse.to_str().unwrap(),
        "--voxel-leaf",
        "0.05",
        "-q",
    ]);
    let record: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(coarse.join("map.json")).unwrap()).unwrap();
    let n_coarse = record["stats"]["points_voxel"].as_u64().unwrap();
    let n_run = run_json(&masked)["dense"]["stats"]["points_voxel"]
        .as_u64()
        .unwrap();
    println!("map rebuilt with a 5 cm voxel leaf: {n_coarse} points (run: {n_run})");
    assert_eq!(record["settings"]["voxel_leaf"], 0.05);
    assert!(
        n_coarse > 0 && n_coarse * 4 < n_run,
        "{n_coarse} vs {n_run}"
    );
    assert_eq!(read_ply(&coarse.join("map.ply")).len() as u64, n_coarse);
    let missing = Command::new(BIN)
        .args(["map", dir.path().join("nothing").to_str().unwrap(), "-q"])
        .output()
        .unwrap();
    assert!(!missing.status.success());
    let e = String::from_utf8_lossy(&missing.stderr);
    assert!(e.contains("run.json"), "{e}");

    // Options: --no-map writes no map; ray insertion clears free space.
    let none = dir.path().join("none");
    rdhslam(&[
        "run",
        s,
        none.to_str().unwrap(),
        "--deterministic",
        "--no-map",
        "--max-frames",
        "10",
        "-q",
    ]);
    assert!(!none.join("map.ply").exists() && !none.join("map.ot").exists());
    assert!(run_json(&none)["dense"].is_null());
    let rays = dir.path().join("rays");
    rdhslam(&[
        "run",
        s,
        rays.to_str().unwrap(),
        "--deterministic",
        "--map-insertion",
        "rays",
        "--mask-dilation",
        "2",
        "--max-frames",
        "20",
        "-q",
    ]);
    let j = run_json(&rays);
    assert_eq!(j["dense"]["settings"]["insertion"], "rays");
    assert_eq!(j["dense"]["settings"]["mask_dilation"], 2);
    let ot = read_octomap_info(&rays.join("map.ot")).unwrap();
    println!(
        "rays (20 frames): {} occupied, {} free leaves",
        ot.occupied_leaves, ot.free_leaves
    );
    assert!(ot.free_leaves > 0 && ot.occupied_leaves > 0);
}
