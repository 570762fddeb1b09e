//! The dense map end to end (`rdhslam run` on a synthetic crowded sequence): the thermal mask
//! keeps people out of the map (ghosts: map points near the true bodies in `people.jsonl` and
//! off the true static surface),
//! the written files are what run.json says, and OctoMap reads the `.ot`/`.bt` back.
//!
//! Map points are compared in the ground-truth world: the SLAM world (the first keyframe's camera)
//! is moved there with the first keyframe's true pose. The measurement itself is library code
//! ([`rdhslam::eval::person_points`]), shared with `rdhslam bench`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{rdhslam, rendered, run_json, BIN};
use rdhslam::core::tum::read_tum;
use rdhslam::dense::read_octomap_info;
use rdhslam::eval::person_points::point_grid::PointGrid;
use rdhslam::eval::person_points::static_surface::true_static_surface;
use rdhslam::eval::person_points::truth_frame::{self, map_in_truth};
use rdhslam::eval::person_points::PersonPointReference;
use rdhslam::eval::Alignment;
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

/// SLAM world -> ground-truth world (see [`rdhslam::eval::person_points::truth_frame`]).
fn slam_to_truth(seq: &Path, out: &Path) -> Alignment {
    let gt = read_tum(&seq.join("groundtruth.txt")).unwrap();
    let kf = read_tum(&out.join("KeyFrameTrajectory.txt")).unwrap();
    truth_frame::slam_to_truth(&gt, &kf).unwrap()
}

/// Share of the true static surface seen at the keyframes (every 4th pixel, one sample per
/// 1 cm cell) with a map point within 3 cm.
fn completeness(seq: &Path, out: &Path, map: &PointGrid) -> f64 {
    let kf = read_tum(&out.join("KeyFrameTrajectory.txt")).unwrap();
    let at_keyframe = |t: f64| kf.poses.iter().any(|k| (k.timestamp - t).abs() < 1e-4);
    let surface = true_static_surface(seq, 4, at_keyframe).unwrap();
    let covered = surface.iter().filter(|p| map.near(p, 0.03)).count();
    covered as f64 / surface.len().max(1) as f64
}

/// Files agree with run.json and read back; returns the PLY points.
fn check_files(out: &Path) -> Vec<[f32; 3]> {
    let j = run_json(out);
    let stats = &j["dense"]["stats"];
    let n = stats["points_map"].as_u64().unwrap() as usize;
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
    let seq = rendered("crowded", 90, &["--rig", "wide_thermal"]);
    let s = seq.to_str().unwrap();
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

    let reference = PersonPointReference::read(&seq).unwrap();
    let mut shares = Vec::new();
    for (name, out) in [("thermal mask", &masked), ("no mask", &plain)] {
        let ply = check_files(out);
        let align = slam_to_truth(&seq, out);
        let map = map_in_truth(&ply, &align);
        let shares_of_map = reference.shares(&map);
        let (near_body, ghost) = (shares_of_map.near_body, shares_of_map.ghosts);
        let complete = completeness(&seq, out, &PointGrid::new(map.iter().copied(), 0.03));
        let j = run_json(out);
        let st = &j["dense"]["stats"];
        println!(
            "{name}: {} keyframes; points {} -> {} (voxel) -> {} (statistical); \
             within 5 cm of a body {:.3}%, of them off the true static surface (ghosts) {:.3}%; \
             completeness {:.1}%; ms statistical {:.0} voxel {:.0} octomap {:.0}; files {}",
            st["keyframes_used"],
            st["points_stitched"],
            st["points_voxel"],
            st["points_statistical"],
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
    let n_coarse = record["stats"]["points_map"].as_u64().unwrap();
    let n_run = run_json(&masked)["dense"]["stats"]["points_map"]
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

#[test]
fn free_space_check_keeps_walkers_outside_the_thermal_view_out_of_the_map() {
    // The paper rig's thermal camera sees about a tenth of the depth frame: walkers outside
    // it are "unknown" pixels, and only the free-space check (keyframes that see through
    // them) keeps them out of the dense map.
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("walking_xyz", 100, &["--rig", "paper"]);
    let plain = dir.path().join("unchecked");
    rdhslam(&[
        "run",
        seq.to_str().unwrap(),
        plain.to_str().unwrap(),
        "--deterministic",
        "--no-free-space-check",
        "-q",
    ]);
    let checked = dir.path().join("checked");
    rdhslam(&[
        "map",
        plain.to_str().unwrap(),
        "--out",
        checked.to_str().unwrap(),
        "-q",
    ]);
    let reference = PersonPointReference::read(&seq).unwrap();
    let align = slam_to_truth(&seq, &plain);
    let mut figures = Vec::new();
    for (name, ply, stats) in [
        (
            "unchecked",
            read_ply(&plain.join("map.ply")),
            run_json(&plain)["dense"]["stats"].clone(),
        ),
        (
            "checked",
            read_ply(&checked.join("map.ply")),
            serde_json::from_str::<serde_json::Value>(
                &std::fs::read_to_string(checked.join("map.json")).unwrap(),
            )
            .unwrap()["stats"]
                .clone(),
        ),
    ] {
        let map = map_in_truth(&ply, &align);
        let ghosts = reference.shares(&map).ghosts;
        let complete = completeness(&seq, &plain, &PointGrid::new(map.iter().copied(), 0.03));
        println!(
            "{name}: {} points, ghosts {:.2}%, completeness {:.1}%; unknown points {}, dropped \
             by the free-space check {} ({:.0} ms)",
            ply.len(),
            ghosts * 100.0,
            complete * 100.0,
            stats["points_unknown"],
            stats["points_free_space_dropped"],
            stats["ms_free_space"].as_f64().unwrap()
        );
        figures.push((
            ghosts,
            complete,
            stats["points_free_space_dropped"].as_u64().unwrap(),
        ));
    }
    let ((g_off, c_off, d_off), (g_on, c_on, d_on)) = (figures[0], figures[1]);
    assert_eq!(d_off, 0, "the check was off");
    assert!(d_on > 0, "the check dropped nothing");
    assert!(
        g_off >= 0.03,
        "ghost share {g_off} without the check: no walkers to test on"
    );
    assert!(
        g_on <= 0.005,
        "ghost share {g_on} with the check (without: {g_off})"
    );
    assert!(
        c_on >= c_off - 0.02,
        "completeness {c_on} with the check, {c_off} without: static surface lost"
    );
}
