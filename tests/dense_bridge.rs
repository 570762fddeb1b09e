//! Dense-mapping backend through the cxx bridge: PCL statistical and voxel filters, the OctoMap
//! ColorOcTree builder, `.ot`/`.bt` files read back with OctoMap, and the error paths.
//!
//! All clouds are synthetic and deterministic (a fixed-seed SplitMix64 generator), so every
//! count asserted here is reproducible.

mod common;
use anyhow::{bail, ensure, Result};
use common::Rng;
use rdhslam::dense::{
    read_octomap_info, statistical_outlier_filter, voxel_filter, ColoredCloud, OctomapBuilder,
    OctomapInfo, VoxelState,
};
use rdhslam::slam::SlamError;
use std::collections::HashSet;
use std::path::Path;

/// The paper's map resolution (voxel filter and OctoMap), metres.
const RES: f64 = 0.015;

/// The message of an expected error.
fn error_of<T: std::fmt::Debug>(result: Result<T, SlamError>) -> Result<String> {
    match result {
        Ok(v) => bail!("expected an error, got Ok({v:?})"),
        Err(e) => Ok(e.to_string()),
    }
}

/// Centre of voxel `(i, j, k)` of the `RES` grid, as f32 (what a cloud stores).
fn cell_centre(i: i64, j: i64, k: i64) -> [f32; 3] {
    [
        ((i as f64 + 0.5) * RES) as f32,
        ((j as f64 + 0.5) * RES) as f32,
        ((k as f64 + 0.5) * RES) as f32,
    ]
}

fn assert_close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tolerance {tol})");
}

// ---- statistical outlier filter ------------------------------------------------------------

const INLIER: [u8; 3] = [0, 200, 0];
const OUTLIER: [u8; 3] = [255, 0, 0];

/// A floor (z = 0) and a wall (x = 0), 15 000 points each with 1 mm noise, plus `outliers`
/// points scattered in a box at least 0.3 m from both planes; inliers green, outliers red.
fn two_planes_with_outliers(outliers: usize) -> ColoredCloud {
    let mut rng = Rng(7);
    let mut cloud = ColoredCloud::new();
    for _ in 0..15_000 {
        let noise = rng.uniform(-0.001, 0.001);
        let p = [rng.uniform(0.0, 1.2), rng.uniform(0.0, 1.2), noise];
        cloud.push(p.map(|v| v as f32), INLIER);
    }
    for _ in 0..15_000 {
        let noise = rng.uniform(-0.001, 0.001);
        let p = [noise, rng.uniform(0.0, 1.2), rng.uniform(0.0, 1.0)];
        cloud.push(p.map(|v| v as f32), INLIER);
    }
    for _ in 0..outliers {
        let p = [
            rng.uniform(0.3, 2.0),
            rng.uniform(0.3, 2.0),
            rng.uniform(0.3, 2.0),
        ];
        cloud.push(p.map(|v| v as f32), OUTLIER);
    }
    cloud
}

#[test]
fn statistical_filter_removes_scattered_outliers_and_keeps_the_planes() -> Result<()> {
    let cloud = two_planes_with_outliers(300);
    let filtered = statistical_outlier_filter(&cloud, 50, 1.0)?;

    assert_eq!(filtered.xyz.len(), filtered.rgb.len());
    let kept_outliers = filtered.rgb.iter().filter(|c| **c == OUTLIER).count();
    let kept_inliers = filtered.rgb.iter().filter(|c| **c == INLIER).count();
    assert!(
        kept_outliers <= 3,
        "{kept_outliers} of 300 outliers survived"
    );
    assert!(
        kept_inliers as f64 >= 0.99 * 30_000.0,
        "only {kept_inliers} of 30000 inliers survived"
    );

    // Survivors are input points, unchanged, in their input order.
    let input: Vec<([u32; 3], [u8; 3])> = cloud
        .xyz
        .iter()
        .zip(&cloud.rgb)
        .map(|(p, c)| (p.map(f32::to_bits), *c))
        .collect();
    let mut cursor = input.iter();
    for (p, c) in filtered.xyz.iter().zip(&filtered.rgb) {
        let key = (p.map(f32::to_bits), *c);
        ensure!(
            cursor.any(|q| *q == key),
            "output point {p:?} is not an input point in input order"
        );
    }
    Ok(())
}

#[test]
fn statistical_filter_argument_errors() -> Result<()> {
    let cloud = two_planes_with_outliers(0);

    let msg = error_of(statistical_outlier_filter(&cloud, 0, 1.0))?;
    assert!(msg.contains("k must be at least 1"), "{msg}");

    let msg = error_of(statistical_outlier_filter(&cloud, 50, f64::NAN))?;
    assert!(msg.contains("stddev multiplier must be finite"), "{msg}");

    let mut few = ColoredCloud::new();
    for i in 0..10 {
        few.push([i as f32, 0.0, 0.0], INLIER);
    }
    let msg = error_of(statistical_outlier_filter(&few, 50, 1.0))?;
    assert!(
        msg.contains("needs more than k = 50 points, got 10"),
        "{msg}"
    );

    let empty = statistical_outlier_filter(&ColoredCloud::new(), 50, 1.0)?;
    assert!(empty.is_empty());

    let mut bad = cloud.clone();
    bad.xyz[17] = [f32::NAN, 0.0, 0.0];
    let msg = error_of(statistical_outlier_filter(&bad, 50, 1.0))?;
    assert!(msg.contains("point 17 is not finite"), "{msg}");

    let mut mismatched = cloud;
    mismatched.rgb.pop();
    let msg = error_of(statistical_outlier_filter(&mismatched, 50, 1.0))?;
    assert!(
        msg.contains("mismatched buffer lengths: xyz holds 30000 points but rgb holds 29999"),
        "{msg}"
    );
    Ok(())
}

// ---- voxel filter -----------------------------------------------------------------------------

#[test]
fn voxel_filter_gives_one_centroid_with_the_mean_colour_per_voxel() -> Result<()> {
    // Four points in each voxel of a 40 x 30 grid at z-cell 10, a quarter voxel off the centre,
    // with colours whose mean is (40, 50, 60).
    let colours = [[10, 20, 30], [30, 40, 50], [50, 60, 70], [70, 80, 90]];
    let offsets = [[-0.25, -0.25], [0.25, -0.25], [-0.25, 0.25], [0.25, 0.25]];
    let mut cloud = ColoredCloud::new();
    for i in 0..40 {
        for j in 0..30 {
            let c = cell_centre(i, j, 10);
            for (o, colour) in offsets.iter().zip(colours) {
                let p = [c[0] + (o[0] * RES) as f32, c[1] + (o[1] * RES) as f32, c[2]];
                cloud.push(p, colour);
            }
        }
    }
    let filtered = voxel_filter(&cloud, RES)?;
    assert_eq!(filtered.len(), 40 * 30);
    let mut cells = HashSet::new();
    for (p, c) in filtered.xyz.iter().zip(&filtered.rgb) {
        for (got, want) in c.iter().zip([40u8, 50, 60]) {
            assert!(got.abs_diff(want) <= 1, "colour {c:?}");
        }
        let cell = p.map(|v| (f64::from(v) / RES).floor() as i64);
        let centre = cell_centre(cell[0], cell[1], cell[2]);
        for a in 0..3 {
            assert_close(f64::from(p[a]), f64::from(centre[a]), 1e-5, "centroid");
        }
        cells.insert(cell);
    }
    assert_eq!(cells.len(), 40 * 30, "one point per voxel");
    Ok(())
}

#[test]
fn voxel_filter_on_a_dense_random_plane_matches_the_grid_extent() -> Result<()> {
    // 50 000 random points on a 0.6 m x 0.45 m patch: 40 x 30 voxels of 1.5 cm, ~42 per voxel.
    let mut rng = Rng(11);
    let mut cloud = ColoredCloud::new();
    for _ in 0..50_000 {
        let p = [
            rng.uniform(0.001, 0.599),
            rng.uniform(0.001, 0.449),
            rng.uniform(1.0055, 1.0095),
        ];
        cloud.push(p.map(|v| v as f32), [120, 130, 140]);
    }
    let filtered = voxel_filter(&cloud, RES)?;
    let expected = 40.0 * 30.0;
    let n = filtered.len() as f64;
    assert!(
        (n - expected).abs() <= 0.02 * expected,
        "{n} voxels, expected about {expected}"
    );
    assert!(filtered.rgb.iter().all(|c| *c == [120, 130, 140]));
    Ok(())
}

#[test]
fn voxel_filter_is_correct_when_pcl_indices_would_overflow() -> Result<()> {
    // Ten clusters of three points spread over ~180 m, leaf 1 mm: the extent spans ~6e15 voxels,
    // far beyond PCL's 32-bit indices (where PCL alone silently returns the input unchanged).
    let leaf = 0.001;
    let mut cloud = ColoredCloud::new();
    let mut centres = Vec::new();
    for c in 0..10i64 {
        let cell = [20_000 * c + 7, 15_000 * c + 3, 10_000 * c + 1];
        let centre = cell.map(|v| (v as f64 + 0.5) * leaf);
        centres.push(centre);
        for (d, colour) in [(-0.0002, 10u8), (0.0, 20), (0.0002, 30)] {
            cloud.push(centre.map(|v| (v + d) as f32), [colour, colour, colour]);
        }
    }
    let filtered = voxel_filter(&cloud, leaf)?;
    assert_eq!(filtered.len(), 10, "one point per cluster");
    for centre in &centres {
        let found = filtered.xyz.iter().zip(&filtered.rgb).any(|(p, c)| {
            (0..3).all(|a| (f64::from(p[a]) - centre[a]).abs() < 1e-4) && *c == [20, 20, 20]
        });
        assert!(found, "no averaged point at {centre:?}: {filtered:?}");
    }
    Ok(())
}

#[test]
fn voxel_filter_argument_errors() -> Result<()> {
    let mut cloud = ColoredCloud::new();
    cloud.push([0.0, 0.0, 0.0], [1, 2, 3]);
    cloud.push([1.0, 0.0, 0.0], [1, 2, 3]);

    for leaf in [0.0, -0.01, f64::NAN, f64::INFINITY] {
        let msg = error_of(voxel_filter(&cloud, leaf))?;
        assert!(msg.contains("leaf size must be finite and > 0"), "{msg}");
    }

    let mut far = cloud.clone();
    far.push([1000.0, 0.0, 0.0], [1, 2, 3]);
    let msg = error_of(voxel_filter(&far, 1e-7))?;
    assert!(msg.contains("does not fit in 32 bits"), "{msg}");

    let mut mismatched = cloud.clone();
    mismatched.rgb.push([0, 0, 0]);
    let msg = error_of(voxel_filter(&mismatched, RES))?;
    assert!(msg.contains("mismatched buffer lengths"), "{msg}");

    assert!(voxel_filter(&ColoredCloud::new(), RES)?.is_empty());
    Ok(())
}

// ---- OctoMap --------------------------------------------------------------------------------

const FLOOR: [u8; 3] = [200, 100, 50];
const WALL: [u8; 3] = [20, 40, 220];

/// Voxel centres of a floor (40 x 30 voxels at z-cell 0) and a wall (x-cell 40, 30 x 20 voxels
/// at z-cells 1..=20): 1800 distinct voxels.
fn floor_and_wall() -> ColoredCloud {
    let mut cloud = ColoredCloud::new();
    for i in 0..40 {
        for j in 0..30 {
            cloud.push(cell_centre(i, j, 0), FLOOR);
        }
    }
    for j in 0..30 {
        for k in 1..=20 {
            cloud.push(cell_centre(40, j, k), WALL);
        }
    }
    cloud
}

fn file_names(dir: &Path) -> Result<Vec<String>> {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        names.push(entry?.file_name().to_string_lossy().into_owned());
    }
    names.sort();
    Ok(names)
}

fn assert_floor_and_wall(info: &OctomapInfo, what: &str) {
    assert_close(info.resolution, RES, 1e-12, what);
    assert_eq!(info.occupied_voxels, 1800, "{what}");
    assert_eq!(
        info.occupied_leaves, 1800,
        "{what}: no 8 siblings are all occupied"
    );
    assert_eq!(info.free_leaves, 0, "{what}");
    assert_eq!(info.free_voxels, 0, "{what}");
    let Some(bounds) = info.occupied_bounds else {
        panic!("{what}: no occupied bounds");
    };
    let want_min = [0.0, 0.0, 0.0];
    let want_max = [41.0 * RES, 30.0 * RES, 21.0 * RES];
    for a in 0..3 {
        assert_close(bounds.min[a], want_min[a], 1e-9, what);
        assert_close(bounds.max[a], want_max[a], 1e-9, what);
    }
}

#[test]
fn point_insertion_round_trips_through_ot_and_bt_files() -> Result<()> {
    let mut map = OctomapBuilder::new(RES)?;
    map.insert_points(&floor_and_wall())?;
    let built = map.info()?;
    assert_eq!(built.tree_type, "ColorOcTree");
    assert_floor_and_wall(&built, "builder");
    assert_eq!(built.colored_leaves, 1800);
    let Some(mean) = built.mean_color else {
        panic!("builder has no colours");
    };
    for a in 0..3 {
        let want = (1200.0 * f64::from(FLOOR[a]) + 600.0 * f64::from(WALL[a])) / 1800.0;
        assert_close(mean[a], want, 1e-9, "mean colour");
    }
    assert_eq!(
        map.state_at([0.5 * RES, 0.5 * RES, 0.5 * RES]),
        VoxelState::Occupied
    );
    assert_eq!(
        map.state_at([0.5 * RES, 0.5 * RES, 5.5 * RES]),
        VoxelState::Unknown
    );

    let dir = tempfile::tempdir()?;
    let ot = dir.path().join("map.ot");
    let bt = dir.path().join("map.bt");
    map.write_ot(&ot)?;
    map.write_bt(&bt)?;
    assert_eq!(
        file_names(dir.path())?,
        ["map.bt", "map.ot"],
        "no temporary left"
    );

    let from_ot = read_octomap_info(&ot)?;
    assert_eq!(
        from_ot, built,
        "the .ot file holds exactly the built ColorOcTree"
    );

    let from_bt = read_octomap_info(&bt)?;
    assert_eq!(from_bt.tree_type, "OcTree");
    assert_floor_and_wall(&from_bt, ".bt");
    assert_eq!(from_bt.colored_leaves, 0);
    assert_eq!(from_bt.mean_color, None);

    // Writing again replaces the files atomically.
    map.insert_points(&floor_and_wall())?;
    map.write_ot(&ot)?;
    assert_eq!(read_octomap_info(&ot)?.occupied_voxels, 1800);
    assert_eq!(file_names(dir.path())?, ["map.bt", "map.ot"]);
    Ok(())
}

/// A wall of 41 x 41 voxels at x-cell 133 (x ~ 2.0 m), centred on the x axis.
fn wall_at_two_metres(colour: [u8; 3]) -> ColoredCloud {
    let mut cloud = ColoredCloud::new();
    for j in -20..=20 {
        for k in -20..=20 {
            cloud.push(cell_centre(133, j, k), colour);
        }
    }
    cloud
}

#[test]
fn scan_insertion_clears_free_space_between_origin_and_wall() -> Result<()> {
    let mut map = OctomapBuilder::new(RES)?;
    // Something seen once at ~1 m on the axis (say, a person who then walks away).
    let ghost = cell_centre(66, 0, 0).map(f64::from);
    let mut ghost_cloud = ColoredCloud::new();
    ghost_cloud.push(cell_centre(66, 0, 0), [9, 9, 9]);
    map.insert_points(&ghost_cloud)?;
    assert_eq!(map.state_at(ghost), VoxelState::Occupied);

    let wall = wall_at_two_metres(WALL);
    let origin = [0.0, 0.0, 0.0];
    map.insert_scan(&wall, origin, None)?;
    // One miss (-0.41 log-odds) does not outweigh one hit (+0.85) ...
    assert_eq!(map.state_at(ghost), VoxelState::Occupied);
    map.insert_scan(&wall, origin, None)?;
    map.insert_scan(&wall, origin, None)?;
    // ... three do.
    assert_eq!(map.state_at(ghost), VoxelState::Free);

    assert_eq!(map.state_at([1.5, 0.1, 0.1]), VoxelState::Free);
    assert_eq!(map.state_at([0.3, -0.02, 0.02]), VoxelState::Free);
    assert_eq!(
        map.state_at(cell_centre(133, 5, -7).map(f64::from)),
        VoxelState::Occupied
    );
    assert_eq!(
        map.state_at([3.0, 0.0, 0.0]),
        VoxelState::Unknown,
        "behind the wall"
    );
    assert_eq!(
        map.state_at([-1.0, 0.0, 0.0]),
        VoxelState::Unknown,
        "behind the sensor"
    );

    let info = map.info()?;
    assert_eq!(info.occupied_voxels, 41 * 41, "only the wall is occupied");
    // The free space is the pyramid from the origin to the wall: base 41 x 41 voxels, height
    // 133 voxels, volume base * height / 3.
    let pyramid = 41.0 * 41.0 * 133.0 / 3.0;
    let free = info.free_voxels as f64;
    assert!(
        free > 0.7 * pyramid && free < 1.3 * pyramid,
        "{free} free voxels, pyramid volume {pyramid}"
    );
    assert!(info.free_leaves > 0);
    // Colours of hits are blended with OctoMap's integrateNodeColor, which darkens a little on
    // every re-observation (weights p and 0.99 - p).
    let Some(mean) = info.mean_color else {
        panic!("no colours");
    };
    for a in 0..3 {
        let want = f64::from(WALL[a]);
        assert!(
            mean[a] <= want && mean[a] >= 0.95 * want - 2.0,
            "mean colour {mean:?}"
        );
    }

    let dir = tempfile::tempdir()?;
    let ot = dir.path().join("scan.ot");
    let bt = dir.path().join("scan.bt");
    map.write_ot(&ot)?;
    map.write_bt(&bt)?;
    assert_eq!(read_octomap_info(&ot)?, info);
    let from_bt = read_octomap_info(&bt)?;
    assert_eq!(from_bt.occupied_voxels, info.occupied_voxels);
    assert_eq!(from_bt.free_voxels, info.free_voxels);
    assert_eq!(from_bt.occupied_bounds, info.occupied_bounds);
    assert!(
        from_bt.leaves <= info.leaves,
        ".bt is pruned at least as much"
    );
    Ok(())
}

#[test]
fn scan_insertion_with_max_range_records_no_hits_beyond_it() -> Result<()> {
    let mut map = OctomapBuilder::new(RES)?;
    map.insert_scan(&wall_at_two_metres(WALL), [0.0, 0.0, 0.0], Some(1.0))?;
    let info = map.info()?;
    assert_eq!(info.occupied_voxels, 0);
    assert_eq!(info.occupied_bounds, None);
    assert!(info.free_voxels > 0);
    assert_eq!(map.state_at([0.5, 0.0, 0.0]), VoxelState::Free);
    assert_eq!(map.state_at([1.5, 0.0, 0.0]), VoxelState::Unknown);
    assert_eq!(
        map.state_at(cell_centre(133, 0, 0).map(f64::from)),
        VoxelState::Unknown
    );
    Ok(())
}

#[test]
fn empty_map_round_trips() -> Result<()> {
    let mut map = OctomapBuilder::new(0.05)?;
    let dir = tempfile::tempdir()?;
    for name in ["empty.ot", "empty.bt"] {
        let path = dir.path().join(name);
        if name.ends_with(".ot") {
            map.write_ot(&path)?;
        } else {
            map.write_bt(&path)?;
        }
        let info = read_octomap_info(&path)?;
        assert_eq!(info.leaves, 0, "{name}");
        assert_eq!(info.occupied_bounds, None, "{name}");
        assert_close(info.resolution, 0.05, 1e-12, name);
    }
    Ok(())
}

#[test]
fn octomap_argument_errors() -> Result<()> {
    for res in [0.0, -1.0, f64::NAN] {
        let msg = error_of(OctomapBuilder::new(res))?;
        assert!(msg.contains("resolution must be finite and > 0"), "{msg}");
    }

    let mut map = OctomapBuilder::new(RES)?;
    let mut mismatched = floor_and_wall();
    mismatched.rgb.truncate(10);
    let msg = error_of(map.insert_points(&mismatched))?;
    assert!(
        msg.contains("mismatched buffer lengths: xyz holds 1800 points but rgb holds 10"),
        "{msg}"
    );
    let msg = error_of(map.insert_scan(&mismatched, [0.0; 3], None))?;
    assert!(msg.contains("mismatched buffer lengths"), "{msg}");

    let mut bad = floor_and_wall();
    bad.xyz[5] = [0.0, f32::INFINITY, 0.0];
    let msg = error_of(map.insert_points(&bad))?;
    assert!(
        msg.contains("point 5") && msg.contains("not finite"),
        "{msg}"
    );
    bad.xyz[5] = [1.0e4, 0.0, 0.0];
    let msg = error_of(map.insert_points(&bad))?;
    assert!(msg.contains("outside the octree's range"), "{msg}");
    let msg = error_of(map.insert_scan(&floor_and_wall(), [f64::NAN, 0.0, 0.0], None))?;
    assert!(
        msg.contains("scan origin") && msg.contains("not finite"),
        "{msg}"
    );
    let msg = error_of(map.insert_scan(&floor_and_wall(), [0.0; 3], Some(0.0)))?;
    assert!(msg.contains("max range must be finite and > 0"), "{msg}");

    // Rejected batches changed nothing.
    assert_eq!(map.info()?.leaves, 0);
    Ok(())
}

#[test]
fn file_errors_name_the_path() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let mut map = OctomapBuilder::new(RES)?;
    map.insert_points(&floor_and_wall())?;

    // Writing into a directory that does not exist.
    let missing = dir.path().join("no-such-dir").join("map.ot");
    let err = map.write_ot(&missing);
    assert!(matches!(err, Err(SlamError::Write { .. })), "{err:?}");
    let msg = error_of(err)?;
    assert!(msg.contains(&missing.display().to_string()), "{msg}");
    assert!(msg.contains("No such file or directory"), "{msg}");
    let msg = error_of(map.write_bt(&dir.path().join("no-such-dir").join("map.bt")))?;
    assert!(msg.contains("no-such-dir/map.bt"), "{msg}");

    // Reading a file that does not exist.
    let absent = dir.path().join("absent.ot");
    let msg = error_of(read_octomap_info(&absent))?;
    assert!(
        msg.contains("cannot open") && msg.contains("absent.ot"),
        "{msg}"
    );

    // A garbage file named .ot.
    let garbage = dir.path().join("garbage.ot");
    std::fs::write(&garbage, b"ply\nformat ascii 1.0\nend_header\n1 2 3\n")?;
    let msg = error_of(read_octomap_info(&garbage))?;
    assert!(
        msg.contains("garbage.ot") && msg.contains("is not an OctoMap file"),
        "{msg}"
    );

    // A truncated .ot.
    let ot = dir.path().join("map.ot");
    map.write_ot(&ot)?;
    let bytes = std::fs::read(&ot)?;
    let truncated = dir.path().join("truncated.ot");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2])?;
    let msg = error_of(read_octomap_info(&truncated))?;
    assert!(
        msg.contains("truncated.ot") && msg.contains("corrupt OctoMap data (truncated)"),
        "{msg}"
    );

    // A valid .ot holding a plain OcTree (root node only): not a ColorOcTree.
    let plain = dir.path().join("plain.ot");
    let mut file = b"# Octomap OcTree file\nid OcTree\nsize 1\nres 0.1\ndata\n".to_vec();
    file.extend_from_slice(&0.0f32.to_le_bytes());
    file.push(0);
    std::fs::write(&plain, &file)?;
    let msg = error_of(read_octomap_info(&plain))?;
    assert!(
        msg.contains("plain.ot") && msg.contains("'OcTree', not a ColorOcTree"),
        "{msg}"
    );

    // A .bt whose nodes nest deeper than OctoMap's 16 levels (OctoMap itself would recurse on).
    let deep = dir.path().join("deep.bt");
    let mut file = b"# Octomap OcTree binary file\nid OcTree\nsize 100\nres 0.1\ndata\n".to_vec();
    file.extend(std::iter::repeat_n(0xFFu8, 1000));
    std::fs::write(&deep, &file)?;
    let msg = error_of(read_octomap_info(&deep))?;
    assert!(msg.contains("deeper than 16 levels"), "{msg}");
    Ok(())
}
