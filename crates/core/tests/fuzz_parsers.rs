//! Fuzz tests of the core's file parsers: the calibration file, the FileStorage YAML reader
//! under it, TUM trajectories, image lists, and a sequence folder with damaged lists and
//! images. Each parser gets a fixed number of mutated and random inputs from a fixed seed; it
//! must return (an error is fine, a panic or a hang is not), and an error must name the file.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../../../tests/common/mutate.rs"]
mod mutate;

use mutate::{guarded, peak_rss, Mutator, RSS_BOUND};
use rdh_core::calibration::{Rig, ThermalEncoding};
use rdh_core::euroc::parse_euroc;
use rdh_core::fs_yaml::Reader;
use rdh_core::image::Image;
use rdh_core::kitti::{parse_kitti_poses, parse_times};
use rdh_core::sequence::{
    read_associations, read_depth_png, read_gray_png, read_list, read_rgb, read_thermal,
    write_depth_png, write_gray_png, write_rgb_png, Sequence, SequenceOptions,
};
use rdh_core::tum::parse_tum;
use std::path::{Path, PathBuf};

const TEXT_CASES: usize = 2000;
const LIST_CASES: usize = 1000;
const FOLDER_CASES: usize = 150;
const PNG_CASES: usize = 40;

/// The calibration files the fuzzing starts from: the paper's rig, and one with a radiometric
/// thermal camera (the other branch of the thermal section).
fn calibration_seeds() -> Vec<String> {
    let paper = Rig::paper();
    let mut radiometric = paper;
    if let Some(t) = radiometric.thermal.as_mut() {
        t.encoding = ThermalEncoding::Radiometric16 {
            kelvin_per_count: 0.01,
            kelvin_offset: 0.0,
        };
    }
    let mut no_thermal = paper;
    no_thermal.thermal = None;
    [paper, radiometric, no_thermal]
        .iter()
        .map(|r| r.to_yaml().unwrap())
        .collect()
}

/// An error must say which file it is about.
fn names_file(err: &impl std::fmt::Display, path: &Path, case: &str) {
    let text = err.to_string();
    assert!(
        text.contains(&path.display().to_string()),
        "{case}: the error does not name {}: {text}",
        path.display()
    );
}

#[test]
fn calibration_parser_survives_mutated_and_random_files() {
    let seeds = calibration_seeds();
    let path = Path::new("fuzz/calibration.yaml");
    let mut m = Mutator::new(0xca11_b7a7);
    let mut accepted = 0;
    for case in 0..TEXT_CASES {
        let text = if case % 10 == 9 {
            String::from_utf8_lossy(&m.random_bytes(400)).into_owned()
        } else {
            let seed = &seeds[case % seeds.len()];
            m.mutate_str(seed)
        };
        let name = format!("calibration case {case}");
        let input = text.clone();
        let result = guarded(&name, Some(text.as_bytes()), move || {
            Rig::parse(&input, Path::new("fuzz/calibration.yaml")).map_err(|e| e.to_string())
        });
        match result {
            Ok(_) => accepted += 1,
            Err(e) => names_file(&e, path, &name),
        }
    }
    println!("calibration: {TEXT_CASES} cases, {accepted} still parse");
}

#[test]
fn filestorage_reader_accessors_survive_mutated_documents() {
    // Every accessor on every key of the document, so each node type meets each accessor.
    let seeds = calibration_seeds();
    let keys = [
        "depth_width",
        "depth_K",
        "depth_distortion",
        "depth_factor",
        "R_d_rgb",
        "t_d_rgb",
        "thermal_polarity",
        "thermal_temp_min",
        "thermal_encoding",
        "missing_key",
    ];
    let mut m = Mutator::new(0xf5_7a11);
    for case in 0..TEXT_CASES {
        let text = m.mutate_str(&seeds[case % seeds.len()]);
        let name = format!("FileStorage case {case}");
        let input = text.clone();
        guarded(&name, Some(text.as_bytes()), move || {
            let path = Path::new("fuzz/doc.yaml");
            let Ok(r) = Reader::open(&input, path) else {
                return;
            };
            for key in keys {
                let _ = r.has(key);
                let _ = r.real(key);
                let _ = r.size(key);
                let _ = r.int(key);
                let _ = r.text(key);
                let _ = r.flag(key);
                for (rows, cols) in [(3, 3), (1, 5), (3, 1)] {
                    let _ = r.matrix(key, rows, cols);
                }
            }
        });
    }
}

/// A matrix header announcing 10^10 elements with a one-element body: refused by its size,
/// not allocated.
#[test]
fn huge_matrix_header_is_refused_without_allocating() {
    let path = Path::new("fuzz/huge.yaml");
    let seed = &calibration_seeds()[0];
    for (rows, cols) in [
        ("100000", "100000"),
        ("2147483647", "2147483647"),
        ("-1", "3"),
    ] {
        let text = seed
            .replacen("rows: 3", &format!("rows: {rows}"), 1)
            .replacen("cols: 3", &format!("cols: {cols}"), 1);
        assert_ne!(&text, seed, "the depth_K header was not found");
        let before = peak_rss();
        let err = Rig::parse(&text, path).expect_err("a huge matrix parsed");
        let grown = peak_rss().saturating_sub(before);
        println!("{rows}x{cols}: {err} (peak RSS +{} kB)", grown >> 10);
        names_file(&err, path, "huge matrix");
        assert!(err.to_string().contains("depth_K"), "{err}");
        assert!(grown < RSS_BOUND, "peak RSS grew by {grown} bytes");
    }
}

#[test]
fn tum_parser_survives_mutated_and_random_trajectories() {
    let seed = "# timestamp tx ty tz qx qy qz qw\n\
                1305031102.175304 1.3405 0.6266 1.6575 0.6574 0.6126 -0.2949 -0.3248\n\
                1305031102.211214 1.3303 0.6256 1.6464 0.6579 0.6161 -0.2932 -0.3189\n\
                1305031102.243211,1.3160,0.6254,1.6302,0.6609,0.6199,-0.2893,-0.3086\n\
                \n\
                1305031102.275326 1.3017 0.6257 1.6137 0.6641 0.6232 -0.2853 -0.2985\n";
    let path = Path::new("fuzz/trajectory.txt");
    let mut m = Mutator::new(0x7_0000_0173);
    for case in 0..TEXT_CASES {
        let text = if case % 10 == 9 {
            String::from_utf8_lossy(&m.random_bytes(300)).into_owned()
        } else {
            m.mutate_str(seed)
        };
        let name = format!("TUM case {case}");
        let input = text.clone();
        let result = guarded(&name, Some(text.as_bytes()), move || {
            parse_tum(&input, Path::new("fuzz/trajectory.txt")).map_err(|e| e.to_string())
        });
        match result {
            Ok(t) => assert!(
                t.poses.iter().all(|p| p.timestamp.is_finite()
                    && p.world_from_cam
                        .translation
                        .vector
                        .iter()
                        .all(|v| v.is_finite())
                    && p.world_from_cam
                        .rotation
                        .coords
                        .iter()
                        .all(|v| v.is_finite())),
                "{name}: a parsed pose is not finite"
            ),
            Err(e) => names_file(&e, path, &name),
        }
    }
}

/// Every pose of a parsed trajectory is finite.
fn all_finite(t: &rdh_core::Trajectory) -> bool {
    t.poses.iter().all(|p| {
        p.timestamp.is_finite()
            && p.world_from_cam
                .translation
                .vector
                .iter()
                .all(|v| v.is_finite())
            && p.world_from_cam
                .rotation
                .coords
                .iter()
                .all(|v| v.is_finite())
    })
}

#[test]
fn kitti_and_euroc_parsers_survive_mutated_and_random_trajectories() {
    let kitti = "9.999978e-01 5.272628e-04 -2.066935e-03 -4.690294e-02 -5.296506e-04 \
                 9.999992e-01 -1.154865e-03 -2.839928e-02 2.066324e-03 1.155958e-03 9.999971e-01 \
                 8.586941e-01\n\
                 1 0 0 0.5 0 1 0 0.25 0 0 1 2\n\
                 0.9362933637250525 0.19866933072881054 -0.28962947721561916 -0.002504213 \
                 -0.18979606112992192 0.980066577854671 0.05871080098074323 -1.292184773 \
                 0.29552020611794605 0.0000000006253907981756957 0.955336489125606 0.995609378\n";
    let euroc = "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],\
                 q_RS_y [],q_RS_z []\n\
                 1403636580838555648,4.688319,-1.786938,0.783338,0.534108,-0.153029,-0.827383,\
                 -0.082152,-0.027876,0.033207,0.800006\n\
                 1305031102175818000, -0.0025, -1.2922, 0.9956, -0.9838, 0.0149, 0.1487, 0.0987\n";
    let times = "0.000000e+00\n1.036000e-01\n2.072000e-01\n";
    let mut m = Mutator::new(0xC5_0000_0E0C);
    for case in 0..TEXT_CASES {
        let (which, seed, path) = match case % 3 {
            0 => ("KITTI", kitti, Path::new("fuzz/poses.txt")),
            1 => ("EuRoC", euroc, Path::new("fuzz/data.csv")),
            _ => ("times", times, Path::new("fuzz/times.txt")),
        };
        let text = if case % 10 == 9 {
            String::from_utf8_lossy(&m.random_bytes(300)).into_owned()
        } else {
            m.mutate_str(seed)
        };
        let name = format!("{which} case {case}");
        let input = text.clone();
        let result = guarded(&name, Some(text.as_bytes()), move || match which {
            "KITTI" => parse_kitti_poses(&input, path)
                .map(|poses| {
                    rdh_core::Trajectory::new(
                        poses
                            .into_iter()
                            .map(|world_from_cam| rdh_core::StampedPose {
                                timestamp: 0.0,
                                world_from_cam,
                            })
                            .collect(),
                    )
                })
                .map_err(|e| e.to_string()),
            "EuRoC" => parse_euroc(&input, path).map_err(|e| e.to_string()),
            _ => parse_times(&input, path)
                .map(|t| {
                    rdh_core::Trajectory::new(
                        t.into_iter()
                            .map(|timestamp| rdh_core::StampedPose {
                                timestamp,
                                world_from_cam: rdh_core::Pose::identity(),
                            })
                            .collect(),
                    )
                })
                .map_err(|e| e.to_string()),
        });
        match result {
            Ok(t) => assert!(all_finite(&t), "{name}: a parsed pose is not finite"),
            Err(e) => names_file(&e, path, &name),
        }
    }
}

#[test]
fn association_file_reader_survives_mutated_and_random_lists() {
    let seed = "# associate.py rgb.txt depth.txt\n\
                1305031102.175304 rgb/1305031102.175304.png 1305031102.160407 \
                depth/1305031102.160407.png\n\
                1305031102.211214 rgb/1305031102.211214.png 1305031102.194330 \
                depth/1305031102.194330.png\n";
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("associations.txt");
    let mut m = Mutator::new(0xA550C);
    for case in 0..LIST_CASES {
        let bytes = if case % 10 == 9 {
            m.random_bytes(300)
        } else {
            m.mutate_text(seed)
        };
        std::fs::write(&path, &bytes).unwrap();
        let name = format!("association case {case}");
        let (p, root) = (path.clone(), dir.path().to_path_buf());
        let result = guarded(&name, Some(&bytes), move || {
            read_associations(&p, &root).map_err(|e| e.to_string())
        });
        match result {
            Ok(pairs) => assert!(
                pairs
                    .windows(2)
                    .all(|w| w[0].1.timestamp <= w[1].1.timestamp),
                "{name}: pairs out of depth order"
            ),
            Err(e) => names_file(&e, &path, &name),
        }
    }
}

#[test]
fn image_list_parser_survives_mutated_and_random_lists() {
    let seed = "# depth maps\n# file: 'x.bag'\n# timestamp filename\n\
                1305031102.160407 depth/1305031102.160407.png\n\
                1305031102.194330 depth/1305031102.194330.png\n\
                \t1305031102.226738   depth/1305031102.226738.png  \n";
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("depth.txt");
    let mut m = Mutator::new(0x1157);
    for case in 0..LIST_CASES {
        let bytes = if case % 10 == 9 {
            m.random_bytes(300)
        } else {
            m.mutate_text(seed)
        };
        std::fs::write(&path, &bytes).unwrap();
        let name = format!("list case {case}");
        let (p, root) = (path.clone(), dir.path().to_path_buf());
        let result = guarded(&name, Some(&bytes), move || {
            read_list(&p, &root).map_err(|e| e.to_string())
        });
        match result {
            Ok(entries) => assert!(
                entries.windows(2).all(|w| w[0].timestamp <= w[1].timestamp),
                "{name}: entries out of order"
            ),
            Err(e) => names_file(&e, &path, &name),
        }
    }
}

/// A small three-stream sequence folder: two frames of 16x12 images.
struct Folder {
    dir: tempfile::TempDir,
    lists: Vec<(PathBuf, String)>,
    images: Vec<(PathBuf, Vec<u8>)>,
}

fn small_folder() -> Folder {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    for sub in ["depth", "rgb", "thermal"] {
        std::fs::create_dir_all(root.join(sub)).unwrap();
    }
    let (w, h) = (16, 12);
    let mut lists = vec![String::new(), String::new(), String::new()];
    for (i, t) in ["0.000000", "0.033333"].iter().enumerate() {
        let depth: Vec<u16> = (0..w * h).map(|p| (500 + 7 * p + i) as u16).collect();
        write_depth_png(
            &root.join(format!("depth/{t}.png")),
            &Image::from_vec(w, h, 1, depth).unwrap(),
        )
        .unwrap();
        let rgb: Vec<u8> = (0..w * h * 3).map(|p| (p * 5 + i) as u8).collect();
        write_rgb_png(
            &root.join(format!("rgb/{t}.png")),
            &Image::from_vec(w, h, 3, rgb).unwrap(),
        )
        .unwrap();
        let grey: Vec<u8> = (0..w * h).map(|p| (p * 3 + i) as u8).collect();
        write_gray_png(
            &root.join(format!("thermal/{t}.png")),
            &Image::from_vec(w, h, 1, grey).unwrap(),
        )
        .unwrap();
        for (list, stream) in lists.iter_mut().zip(["depth", "rgb", "thermal"]) {
            list.push_str(&format!("{t} {stream}/{t}.png\n"));
        }
    }
    let lists: Vec<(PathBuf, String)> = ["depth.txt", "rgb.txt", "thermal.txt"]
        .iter()
        .zip(lists)
        .map(|(name, text)| {
            let p = root.join(name);
            std::fs::write(&p, &text).unwrap();
            (p, text)
        })
        .collect();
    let images = ["depth", "rgb", "thermal"]
        .iter()
        .map(|s| {
            let p = root.join(format!("{s}/0.000000.png"));
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect();
    Folder { dir, lists, images }
}

/// Open the folder and load every frame; any error must name a file or the folder.
fn open_and_load(root: PathBuf) -> Result<usize, String> {
    let seq = Sequence::open(&root, &SequenceOptions::default()).map_err(|e| e.to_string())?;
    let mut loaded = 0;
    for i in 0..seq.len() {
        if seq.load(i).is_ok() {
            loaded += 1;
        }
    }
    Ok(loaded)
}

#[test]
fn sequence_folder_survives_mutated_lists() {
    let f = small_folder();
    let mut m = Mutator::new(0x5e9);
    for case in 0..FOLDER_CASES {
        let (path, text) = &f.lists[case % f.lists.len()];
        let bytes = m.mutate_text(text);
        std::fs::write(path, &bytes).unwrap();
        let name = format!("folder list case {case} ({})", path.display());
        let root = f.dir.path().to_path_buf();
        if let Err(e) = guarded(&name, Some(&bytes), move || open_and_load(root)) {
            assert!(
                e.contains(&f.dir.path().display().to_string()),
                "{name}: {e}"
            );
        }
        std::fs::write(path, text).unwrap();
    }
}

#[test]
fn image_readers_survive_mutated_and_random_pngs() {
    let f = small_folder();
    let mut m = Mutator::new(0x9e6);
    for case in 0..PNG_CASES {
        let (path, good) = &f.images[case % f.images.len()];
        let bytes = if case % 8 == 7 {
            // A PNG signature over noise, so the decoder gets past the format sniffing.
            let mut b = b"\x89PNG\r\n\x1a\n".to_vec();
            b.extend(m.random_bytes(200));
            b
        } else {
            m.mutate(good)
        };
        std::fs::write(path, &bytes).unwrap();
        let name = format!("image case {case} ({})", path.display());
        let p = path.clone();
        let errors = guarded(&name, Some(&bytes), move || {
            let errs: Vec<String> = [
                read_depth_png(&p).err(),
                read_rgb(&p).err(),
                read_thermal(&p, None).err(),
                read_thermal(&p, Some(ThermalEncoding::Agc8)).err(),
                read_gray_png(&p).err(),
            ]
            .into_iter()
            .flatten()
            .map(|e| e.to_string())
            .collect();
            errs
        });
        for e in errors {
            names_file(&e, path, &name);
        }
        // The whole folder once with the damaged image in it.
        let root = f.dir.path().to_path_buf();
        let _ = guarded(&name, None, move || open_and_load(root));
        std::fs::write(path, good).unwrap();
    }
}

/// Found by the settings fuzzing: a document whose top level is a list or a scalar made
/// OpenCV assert on the first key lookup, an error that did not name the file.
#[test]
fn document_that_is_not_a_map_is_an_error_naming_the_file() {
    let path = Path::new("fuzz/list.yaml");
    for text in [
        "%YAML:1.0\n---\n- 1\n- 2\n",
        "%YAML:1.0\n---\n42\n",
        "%YAML:1.0\n---\n[depth_width, 512]\n",
    ] {
        let err = Rig::parse(text, path).expect_err("a list parsed as a rig");
        println!("{err}");
        names_file(&err, path, "top-level list");
    }
}

/// The size check on matrix headers compares element counts: a transposed vector (5x1
/// distortion, 1x3 translation) reads as before.
#[test]
fn transposed_vectors_still_read() {
    let seed = &calibration_seeds()[2];
    let distortion = seed.replace("rows: 1\n   cols: 5", "rows: 5\n   cols: 1");
    assert_ne!(&distortion, seed, "no distortion header found");
    let text = distortion.replacen("rows: 3\n   cols: 1", "rows: 1\n   cols: 3", 1);
    assert_ne!(text, distortion, "no translation header found");
    let rig = Rig::parse(&text, Path::new("fuzz/transposed.yaml")).unwrap();
    assert_eq!(rig, Rig::parse(seed, Path::new("fuzz/seed.yaml")).unwrap());
}
