//! TUM RGB-D benchmark folders: `rgb.txt`, `depth.txt`, `rgb/`, `depth/` (16-bit PNG, 5000
//! units per metre), the pairs of the benchmark's `associate.py` (`--associations`) and the
//! calibration presets in `config/`; and the trajectory formats a run writes besides TUM.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{largest_pose_differences, rdhslam, rendered, run_json, BIN};
use rdhslam::core::euroc::read_euroc;
use rdhslam::core::kitti::{read_kitti, KittiTimes};
use rdhslam::core::sequence::{read_depth_png, write_depth_png};
use rdhslam::core::tum::read_tum;
use rdhslam::core::{Distortion, Pose, Rig};
use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

/// A short static scene: the comparison needs a tracked trajectory, not a hard one.
const FRAMES: usize = 40;

/// The colour stamps run on a clock 1000 s ahead of the depth stamps (as two unsynchronised
/// drivers may): pairing by time finds no partner, so only the association file pairs them.
/// (A small delay would not show it: 30 ms after one depth frame is 3 ms before the next.)
const RGB_CLOCK_OFFSET: f64 = 1000.0;

/// (timestamp as written, file name) of each line of a list.
fn list(path: &Path) -> Vec<(String, String)> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let mut f = l.split_whitespace();
            let stamp = f.next().unwrap().to_owned();
            let file = Path::new(f.next().unwrap());
            (
                stamp,
                file.file_name().unwrap().to_string_lossy().into_owned(),
            )
        })
        .collect()
}

/// The synthetic sequence `seq` rewritten twice as a same-camera RGB-D set: colour = the true
/// colour of each depth pixel (`registered_rgb/`), as a Kinect's registered depth gives it.
/// `plain` in rdhslam's layout (millimetres, lists paired by time, calibration.yaml);
/// `tum` as the benchmark has it (depth x5, colour stamps on another clock, associations.txt, no
/// calibration in the folder). Returns the TUM layout's calibration file.
fn write_layouts(seq: &Path, plain: &Path, tum: &Path) -> std::path::PathBuf {
    let synth_rig = Rig::read(&seq.join("calibration.yaml")).unwrap();
    let camera = synth_rig.depth;
    let mut rig = Rig {
        depth: camera,
        depth_factor: 1000.0,
        rgb: camera,
        rgb_from_depth: Pose::identity(),
        thermal: None,
    };
    let mut lists = [String::new(), String::new(), String::new(), String::new()];
    let [plain_rgb, plain_depth, tum_rgb, tum_depth] = &mut lists;
    *tum_rgb = "# color images\n# timestamp filename\n".into();
    *tum_depth = "# depth maps\n# timestamp filename\n".into();
    let mut associations = String::new();
    for root in [plain, tum] {
        std::fs::create_dir_all(root.join("rgb")).unwrap();
        std::fs::create_dir_all(root.join("depth")).unwrap();
    }
    let mut too_far = 0;
    for (stamp, name) in list(&seq.join("depth.txt")) {
        let mut depth = read_depth_png(&seq.join("depth").join(&name)).unwrap();
        // 5000 units per metre end at 13.1 m; both layouts lose the same far pixels.
        for d in &mut depth.data {
            if u32::from(*d) * 5 >= 65535 {
                *d = 0;
                too_far += 1;
            }
        }
        write_depth_png(&plain.join("depth").join(&name), &depth).unwrap();
        for d in &mut depth.data {
            *d *= 5;
        }
        write_depth_png(&tum.join("depth").join(&name), &depth).unwrap();
        let colour = seq.join("registered_rgb").join(&name);
        std::fs::copy(&colour, plain.join("rgb").join(&name)).unwrap();
        std::fs::copy(&colour, tum.join("rgb").join(&name)).unwrap();
        let t_rgb = format!("{:.6}", stamp.parse::<f64>().unwrap() + RGB_CLOCK_OFFSET);
        writeln!(plain_rgb, "{stamp} rgb/{name}").unwrap();
        writeln!(plain_depth, "{stamp} depth/{name}").unwrap();
        writeln!(tum_rgb, "{t_rgb} rgb/{name}").unwrap();
        writeln!(tum_depth, "{stamp} depth/{name}").unwrap();
        writeln!(associations, "{t_rgb} rgb/{name} {stamp} depth/{name}").unwrap();
    }
    println!("{too_far} depth pixels beyond 13.1 m set to no measurement in both layouts");
    let [plain_rgb, plain_depth, tum_rgb, tum_depth] = lists;
    std::fs::write(plain.join("rgb.txt"), plain_rgb).unwrap();
    std::fs::write(plain.join("depth.txt"), plain_depth).unwrap();
    std::fs::write(tum.join("rgb.txt"), tum_rgb).unwrap();
    std::fs::write(tum.join("depth.txt"), tum_depth).unwrap();
    std::fs::write(tum.join("associations.txt"), associations).unwrap();
    rig.write(&plain.join("calibration.yaml")).unwrap();
    rig.depth_factor = 5000.0;
    let calibration = tum.with_extension("calibration.yaml");
    rig.write(&calibration).unwrap();
    calibration
}

#[test]
fn tum_layout_with_associations_gives_the_plain_layouts_trajectory() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("static", FRAMES, &[]);
    let (plain, tum) = (dir.path().join("plain"), dir.path().join("tum"));
    let calibration = write_layouts(&seq, &plain, &tum);
    let (out_plain, out_tum) = (dir.path().join("out_plain"), dir.path().join("out_tum"));
    let s = |p: &Path| p.to_str().unwrap().to_owned();
    let common = ["--no-thermal-mask", "--deterministic", "--no-map", "-q"];
    rdhslam(
        &[
            &[
                "run",
                &s(&plain),
                &s(&out_plain),
                "--trajectory-format",
                "kitti",
            ][..],
            &common,
        ]
        .concat(),
    );
    let associations = tum.join("associations.txt");
    let tum_args = [
        "run",
        &s(&tum),
        &s(&out_tum),
        "--calibration",
        &s(&calibration),
        "--trajectory-format",
        "euroc",
    ];
    // Paired by time, no colour image is close enough: the association file is what pairs them.
    let refused = Command::new(BIN)
        .args([&tum_args[..], &common].concat())
        .output()
        .unwrap();
    assert!(!refused.status.success());
    let e = String::from_utf8_lossy(&refused.stderr);
    assert!(
        e.contains("no depth image has a colour partner within 0.02 s"),
        "{e}"
    );
    rdhslam(
        &[
            &tum_args[..],
            &["--associations", &s(&associations)],
            &common,
        ]
        .concat(),
    );

    for name in ["CameraTrajectory.txt", "KeyFrameTrajectory.txt"] {
        let a = read_tum(&out_plain.join(name)).unwrap();
        let b = read_tum(&out_tum.join(name)).unwrap();
        let identical = std::fs::read(out_plain.join(name)).unwrap()
            == std::fs::read(out_tum.join(name)).unwrap();
        let (dt, dr) = largest_pose_differences(&a, &b);
        println!(
            "{name}: {} poses, byte-identical: {identical}, largest difference {dt:.3e} m, \
             {dr:.3e} rad",
            a.len()
        );
        // Depth in metres is the file value times the rounded reciprocal of the factor, and the
        // reciprocals of 1000 and 5000 differ in their last bit: the layouts may differ by
        // float rounding, which 40 frames of tracking amplify (measured 1.7e-4 m, 4.1e-5 rad),
        // a wrong pairing or scale by centimetres.
        assert!(dt <= 1e-3 && dr <= 1e-3, "{name}: {dt} m, {dr} rad");
    }
    let camera = read_tum(&out_plain.join("CameraTrajectory.txt")).unwrap();
    assert_eq!(camera.len(), FRAMES, "every frame tracked");
    let j = run_json(&out_tum);
    assert_eq!(j["associations"].as_str(), Some(s(&associations).as_str()));
    assert_eq!(j["trajectory_format"], "euroc");
    // `rdhslam map` opens the run's sequence again: only through the recorded association file
    // does it find the frames.
    let map = out_tum.join("map");
    rdhslam(&["map", &s(&out_tum), "--out", &s(&map), "-q"]);
    assert!(std::fs::metadata(map.join("map.ply")).unwrap().len() > 1000);

    // The other formats beside the TUM files: the same poses and times.
    for (out, name) in [
        (&out_plain, "CameraTrajectory"),
        (&out_plain, "KeyFrameTrajectory"),
    ] {
        let tum_file = read_tum(&out.join(format!("{name}.txt"))).unwrap();
        let times = out.join(format!("{name}.kitti.times.txt"));
        let kitti = read_kitti(
            &out.join(format!("{name}.kitti.txt")),
            KittiTimes::File(&times),
        )
        .unwrap();
        let (dt, dr) = largest_pose_differences(&tum_file, &kitti);
        assert!(dt < 1e-15 && dr < 1e-15, "{name} KITTI: {dt} m, {dr} rad");
    }
    for name in ["CameraTrajectory", "KeyFrameTrajectory"] {
        let tum_file = read_tum(&out_tum.join(format!("{name}.txt"))).unwrap();
        let euroc = read_euroc(&out_tum.join(format!("{name}.euroc.csv"))).unwrap();
        let (dt, dr) = largest_pose_differences(&tum_file, &euroc);
        assert!(dt < 1e-15 && dr < 1e-15, "{name} EuRoC: {dt} m, {dr} rad");
    }
    assert!(!out_tum.join("CameraTrajectory.kitti.txt").exists());
    assert!(!out_plain.join("CameraTrajectory.euroc.csv").exists());
}

#[test]
fn tum_presets_hold_the_published_intrinsics() {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
    let presets = [
        (
            "tum_fr1.yaml",
            [517.306408, 516.469215, 318.643040, 255.313989],
            [0.262383, -0.953104, -0.005358, 0.002628, 1.163314],
        ),
        (
            "tum_fr2.yaml",
            [520.908620, 521.007327, 325.141442, 249.701764],
            [0.231222, -0.784899, -0.003257, -0.000105, 0.917205],
        ),
        ("tum_fr3.yaml", [535.4, 539.2, 320.1, 247.6], [0.0; 5]),
    ];
    for (name, k, d) in presets {
        let rig = Rig::read(&config.join(name)).unwrap();
        let c = rig.depth;
        assert_eq!([c.fx, c.fy, c.cx, c.cy], k, "{name}");
        assert_eq!(c.distortion, Distortion::from_array(d), "{name}");
        assert_eq!((c.width, c.height), (640, 480), "{name}");
        assert_eq!(rig.depth_factor, 5000.0, "{name}");
        assert_eq!(rig.rgb, c, "{name}: depth is registered to colour");
        assert_eq!(rig.rgb_from_depth, Pose::identity(), "{name}");
        assert!(rig.thermal.is_none(), "{name}");
    }
}

fn orbslam_fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/orbslam")
        .join(name)
}

/// Run `rdhslam settings import` and return its (stdout, stderr).
fn import(args: &[&str]) -> (String, String) {
    let out = rdhslam(&[&["settings", "import"][..], args].concat());
    (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// ORB-SLAM2's TUM1.yaml and the same camera in ORB-SLAM3's format 1.0, both written by PyYAML
/// (`tests/fixtures/orbslam/make_orbslam_settings.py`), give the fr1 preset and ORB-SLAM's
/// values in rdhslam's settings; the keys without an rdhslam setting are listed.
#[test]
fn orb_slam_settings_files_are_imported() {
    use rdhslam::pipeline::settings::RunSettings;
    let dir = tempfile::tempdir().unwrap();
    let preset =
        Rig::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("config/tum_fr1.yaml")).unwrap();
    let s = |p: &Path| p.to_str().unwrap().to_owned();

    let orbslam2 = orbslam_fixture("orbslam2_tum1.yaml");
    let out2 = dir.path().join("orbslam2");
    // ORB-SLAM2's files have no image size: it must be given.
    let refused = Command::new(BIN)
        .args(["settings", "import", &s(&orbslam2), &s(&out2)])
        .output()
        .unwrap();
    assert!(!refused.status.success());
    let e = String::from_utf8_lossy(&refused.stderr);
    assert!(
        e.contains("orbslam2_tum1.yaml") && e.contains("Camera.width") && e.contains("--size"),
        "{e}"
    );
    let (said, warned) = import(&[&s(&orbslam2), &s(&out2), "--size", "640x480"]);
    assert_eq!(Rig::read(&out2.join("calibration.yaml")).unwrap(), preset);
    let settings = RunSettings::read(&out2.join("settings.yaml")).unwrap();
    let mut want = RunSettings {
        bf: 40.0,
        ..RunSettings::default()
    };
    assert_eq!(settings, want);
    assert!(warned.contains("10 keys not converted"), "{warned}");
    for key in ["Viewer.KeyFrameSize", "Viewer.ViewpointF"] {
        assert!(warned.contains(key), "{warned}");
    }
    assert!(said.contains("Camera.RGB: not needed"), "{said}");
    let text = std::fs::read_to_string(out2.join("settings.yaml")).unwrap();
    assert!(text.contains("# Not converted (no rdhslam setting): Viewer.KeyFrameSize"));

    // ORB-SLAM3 format 1.0: other key names, the baseline in metres.
    let orbslam3 = orbslam_fixture("orbslam3_v1.yaml");
    let out3 = dir.path().join("orbslam3");
    let (said, warned) = import(&[&s(&orbslam3), &s(&out3)]);
    assert_eq!(Rig::read(&out3.join("calibration.yaml")).unwrap(), preset);
    let settings = RunSettings::read(&out3.join("settings.yaml")).unwrap();
    want.bf = settings.bf;
    want.orb.n_features = 1500;
    assert_eq!(settings, want);
    // The file writes bf with six decimals.
    assert!(
        (settings.bf - 0.07732 * 517.306408).abs() < 1e-6,
        "{}",
        settings.bf
    );
    assert!(
        warned.contains("2 keys not converted")
            && warned.contains("Viewer.KeyFrameSize")
            && warned.contains("System.thFarPoints"),
        "{warned}"
    );
    for key in ["File.version", "Camera.type", "Camera.RGB"] {
        assert!(said.contains(&format!("{key}: not needed")), "{said}");
    }

    // Existing files stay unless --force; bad values are named with the file.
    let again = Command::new(BIN)
        .args(["settings", "import", &s(&orbslam3), &s(&out3)])
        .output()
        .unwrap();
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    import(&[&s(&orbslam3), &s(&out3), "--force", "-q"]);
    let text = std::fs::read_to_string(&orbslam3).unwrap();
    for (from, to, want) in [
        (
            "ORBextractor.nFeatures: 1500",
            "ORBextractor.nFeatures: 12.5",
            "key `ORBextractor.nFeatures`: expected a whole number",
        ),
        (
            "Camera.type: PinHole",
            "Camera.type: KannalaBrandt8",
            "only pinhole cameras",
        ),
        (
            "RGBD.DepthMapFactor: 5000.0\n",
            "",
            "missing key `DepthMapFactor`",
        ),
        (
            "Camera1.fx: 517.306408",
            "Camera1.fx: -5",
            "key `Camera1.fx`: must be > 0",
        ),
    ] {
        let bad = dir.path().join("bad.yaml");
        assert!(text.contains(from), "{from}");
        std::fs::write(&bad, text.replace(from, to)).unwrap();
        let out = Command::new(BIN)
            .args(["settings", "import", &s(&bad), &s(&dir.path().join("bad"))])
            .output()
            .unwrap();
        assert!(!out.status.success());
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains("bad.yaml") && e.contains(want), "{want}: {e}");
    }
}
