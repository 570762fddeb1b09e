//! Fuzz tests of the core's file parsers: the calibration file, the FileStorage YAML reader
//! under it, TUM trajectories, image lists, and a sequence folder with damaged lists and
//! images. Each parser gets a fixed number of mutated and random inputs from a fixed seed; it
//! must return (an error is fine, a panic or a hang is not), and an error must name the file.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../../../tests/common/mutate.rs"]
mod mutate;

use mutate::{guarded, peak_rss, Mutator, RSS_BOUND};
use rdh_core::calibration::{Rig, ThermalEncoding};
use rdh_core::fs_yaml::Reader;
use rdh_core::image::Image;
use rdh_core::sequence::{
    read_depth_png, read_gray_png, read_list, read_rgb, read_thermal, write_depth_png,
    write_gray_png, write_rgb_png, Sequence, SequenceOptions,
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
