//! Recorded bags end to end: a synthetic walking_xyz sequence is written as ROS 1 and ROS 2
//! bags by independent writers (`scripts/seq2bag.py`: Debian's python3-rosbag, PyPI rosbags;
//! `scripts/setup` installs them) and run through `rdhslam run BAG` and `rdhslam import` +
//! `run`, against the run of the folder itself.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{ate, rdhslam, rendered, run_json, BIN};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

const FRAMES: usize = 150;
const SCALE: &str = "0.75";
const RUN_FLAGS: [&str; 5] = ["--deterministic", "--no-map", "--feature-strip", "0", "-q"];
const THERMAL_TOPIC: &str = "/thermal/image_raw";

/// The Python that has the bag writers: `$RDH_BAG_PYTHON`, or the venv `scripts/setup` makes
/// in the target folder.
fn python() -> PathBuf {
    common::setup_venv_python("bagenv", "RDH_BAG_PYTHON", "the bag writers")
}

/// Write `seq` as a bag at `out` with `scripts/seq2bag.py` and `extra` options.
fn seq2bag(seq: &Path, out: &Path, extra: &[&str]) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/seq2bag.py");
    let o = Command::new(python())
        .arg(script)
        .arg(seq)
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "seq2bag {extra:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Run the CLI, expecting failure; returns stderr.
fn fails(args: &[&str]) -> String {
    let o = Command::new(BIN).args(args).output().unwrap();
    assert!(
        !o.status.success(),
        "rdhslam {args:?} succeeded unexpectedly"
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The rendered sequence and its folder run, shared by the tests of this binary.
struct Fixture {
    dir: PathBuf,
    seq: PathBuf,
    folder_run: PathBuf,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("bag-e2e");
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let seq = rendered("walking_xyz", FRAMES, &["--scale", SCALE]);
        let folder_run = dir.join("run-folder");
        run(&seq, &folder_run, &[]);
        Fixture {
            dir,
            seq,
            folder_run,
        }
    })
}

/// `rdhslam run INPUT OUT` with the thermal mask and the test flags.
fn run(input: &Path, out: &Path, extra: &[&str]) -> Output {
    rdhslam(&[&["run", s(input), s(out)][..], &RUN_FLAGS, extra].concat())
}

fn bag_run(bag: &Path, out: &Path, extra: &[&str]) -> Output {
    let calibration = fixture().seq.join("calibration.yaml");
    run(
        bag,
        out,
        &[
            &[
                "--calibration",
                s(&calibration),
                "--thermal-topic",
                THERMAL_TOPIC,
            ][..],
            extra,
        ]
        .concat(),
    )
}

fn trajectory(out: &Path) -> String {
    std::fs::read_to_string(out.join("CameraTrajectory.txt")).unwrap()
}

#[test]
fn raw_bags_give_the_folder_trajectory_byte_for_byte() {
    let f = fixture();
    let want = trajectory(&f.folder_run);
    let folder_frames = run_json(&f.folder_run)["frames"].as_u64().unwrap();
    let tracked = want.lines().filter(|l| !l.starts_with('#')).count();
    assert!(tracked >= 140, "the folder run tracked {tracked} frames");
    let calibration = f.seq.join("calibration.yaml");
    // One writer per container: a ROS 1 bag file, an MCAP file inside its ROS 2 folder, and a
    // .db3 bag read through its folder's metadata.yaml. All three at once (each is 600 MB): the
    // writers and the deterministic runs use one core each.
    std::thread::scope(|scope| {
        for (i, format) in ["ros1", "mcap", "db3"].iter().enumerate() {
            let (want, calibration) = (&want, &calibration);
            scope
                .spawn(move || check_raw_container(f, i, format, want, calibration, folder_frames));
        }
    });
    let (rmse, n) = ate(&f.seq, &f.folder_run);
    println!(
        "folder, and 3 bags through run and through import + run: {n} poses, ATE {:.2} cm, \
         trajectories identical",
        rmse * 100.0
    );
}

/// One container of the raw-bag test: write the fixture's sequence as `format`, run it and its
/// import, and compare both with the folder run.
fn check_raw_container(
    f: &Fixture,
    i: usize,
    format: &str,
    want: &str,
    calibration: &Path,
    folder_frames: u64,
) {
    let written = f.dir.join(format!("raw-{format}"));
    seq2bag(
        &f.seq,
        &written,
        &["--format", format, "--thermal-topic", THERMAL_TOPIC],
    );
    let bag = match format {
        "mcap" => written.join(format!("raw-{format}.mcap")),
        _ => written.clone(),
    };
    let out = f.dir.join(format!("run-bag-{i}"));
    let o = bag_run(&bag, &out, &[]);
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        trajectory(&out) == want,
        "run {}: not the folder run's trajectory",
        bag.display()
    );
    let j = run_json(&out);
    assert_eq!(j["frames"].as_u64().unwrap(), folder_frames);
    let b = &j["bag"];
    assert_eq!(b["frames"].as_u64().unwrap(), folder_frames, "{b}");
    // Every list entry became a message: 3 image streams and a CameraInfo beside each.
    assert_eq!(b["messages"].as_u64().unwrap(), 6 * FRAMES as u64, "{b}");
    assert_eq!(
        b["depth"]["unpaired"].as_u64().unwrap(),
        FRAMES as u64 - folder_frames,
        "{b}"
    );
    assert!(b["damage"].is_null());
    // Import, then run the folder it wrote.
    let imported = f.dir.join(format!("imported-{i}"));
    rdhslam(&[
        "import",
        s(&bag),
        s(&imported),
        "--thermal-topic",
        THERMAL_TOPIC,
        "--calibration",
        s(calibration),
        "-q",
    ]);
    let out = f.dir.join(format!("run-imported-{i}"));
    run(&imported, &out, &[]);
    assert!(
        trajectory(&out) == want,
        "import of {}: not the folder run's trajectory",
        bag.display()
    );
    let _ = std::fs::remove_dir_all(&imported);
    let _ = std::fs::remove_dir_all(&written);
    let _ = std::fs::remove_file(&written);
}

#[test]
fn jpeg_colour_and_compressed_depth_cost_at_most_ten_percent_of_ate() {
    let f = fixture();
    let bag = f.dir.join("compressed.bag");
    seq2bag(
        &f.seq,
        &bag,
        &[
            "--format",
            "ros1",
            "--colour",
            "jpeg",
            "--depth",
            "compressed",
            "--thermal-topic",
            THERMAL_TOPIC,
        ],
    );
    let out = f.dir.join("run-compressed");
    bag_run(
        &bag,
        &out,
        &[
            "--rgb-topic",
            "/kinect2/hd/image_color/compressed",
            "--depth-topic",
            "/kinect2/sd/image_depth_rect/compressedDepth",
        ],
    );
    let (folder, n_folder) = ate(&f.seq, &f.folder_run);
    let (compressed, n) = ate(&f.seq, &out);
    println!(
        "ATE: folder {:.3} cm ({n_folder} poses), JPEG colour + compressedDepth {:.3} cm ({n} poses), {:+.1} %",
        folder * 100.0,
        compressed * 100.0,
        (compressed / folder - 1.0) * 100.0
    );
    assert!(n + 3 >= n_folder, "{n} vs {n_folder} poses");
    // One-sided: lossy input may not cost accuracy. A lower ATE is no failure of the decoders:
    // two runs on inputs that differ by JPEG noise take different keyframe decisions early
    // and end 25 % apart either way (measured 1.74 vs 2.38 cm and 2.30 vs 2.34 cm on these
    // frames with two schedules of local mapping).
    assert!(
        compressed <= 1.10 * folder,
        "ATE {compressed} m vs {folder} m"
    );
    let _ = std::fs::remove_file(&bag);
}

#[test]
fn metres_as_32fc1_give_the_millimetre_trajectory() {
    let f = fixture();
    let bag = f.dir.join("float-depth");
    seq2bag(
        &f.seq,
        &bag,
        &[
            "--format",
            "mcap",
            "--depth",
            "32FC1",
            "--thermal-topic",
            THERMAL_TOPIC,
        ],
    );
    let out = f.dir.join("run-32fc1");
    bag_run(&bag, &out, &[]);
    assert!(
        trajectory(&out) == trajectory(&f.folder_run),
        "32FC1 metres and 16UC1 millimetres differ"
    );
    let _ = std::fs::remove_dir_all(&bag);
}

#[test]
fn a_truncated_bag_gives_the_frames_before_the_damage() {
    let f = fixture();
    let full = f.dir.join("to-cut.bag");
    seq2bag(
        &f.seq,
        &full,
        &[
            "--format",
            "ros1",
            "--frames",
            "60",
            "--thermal-topic",
            THERMAL_TOPIC,
        ],
    );
    let bytes = std::fs::read(&full).unwrap();
    let cut = f.dir.join("cut.bag");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = f.dir.join("run-cut");
    let o = bag_run(&cut, &out, &[]);
    let warning = String::from_utf8_lossy(&o.stderr);
    assert!(
        warning.contains("cut.bag: damaged at byte")
            && warning.contains("whole messages")
            && warning.contains("truncated"),
        "{warning}"
    );
    let j = run_json(&out);
    let frames = j["frames"].as_u64().unwrap() as usize;
    assert!(
        (30..55).contains(&frames),
        "{frames} frames before the damage"
    );
    assert!(j["bag"]["damage"].as_str().unwrap().contains("damaged"));
    // The frames before the damage are the folder's first frames: the same run.
    let reference = f.dir.join("run-folder-prefix");
    run(&f.seq, &reference, &["--max-frames", &frames.to_string()]);
    assert!(
        trajectory(&out) == trajectory(&reference),
        "the cut bag's run differs from the folder's first {frames} frames"
    );
    // MCAP cut short: info names the damage, the messages before it are counted.
    let mcap_dir = f.dir.join("to-cut-mcap");
    seq2bag(
        &f.seq,
        &mcap_dir,
        &[
            "--format",
            "mcap",
            "--frames",
            "20",
            "--thermal-topic",
            THERMAL_TOPIC,
        ],
    );
    let mcap = mcap_dir.join("to-cut-mcap.mcap");
    let bytes = std::fs::read(&mcap).unwrap();
    let cut_mcap = f.dir.join("cut.mcap");
    std::fs::write(&cut_mcap, &bytes[..bytes.len() / 2]).unwrap();
    let info = rdhslam(&["bag", "info", s(&cut_mcap), "--json"]);
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    let messages = info["messages"].as_u64().unwrap();
    assert!(
        (30..90).contains(&messages),
        "{messages} messages before the damage"
    );
    assert!(
        info["damage"].as_str().unwrap().contains("truncated"),
        "{info}"
    );
    for p in [&full, &cut, &cut_mcap] {
        let _ = std::fs::remove_file(p);
    }
    let _ = std::fs::remove_dir_all(&mcap_dir);
}

#[test]
fn bad_input_is_a_clear_error_naming_topic_and_message() {
    let f = fixture();
    let calibration = f.seq.join("calibration.yaml");
    let bag = f.dir.join("small.bag");
    seq2bag(
        &f.seq,
        &bag,
        &[
            "--format",
            "ros1",
            "--frames",
            "8",
            "--thermal-topic",
            THERMAL_TOPIC,
        ],
    );
    let out = f.dir.join("run-bad");
    let base = [
        "run",
        s(&bag),
        s(&out),
        "--calibration",
        s(&calibration),
        "-q",
    ];
    // A misspelt topic: the error lists the topics the bag has.
    let e = fails(
        &[
            &base[..],
            &[
                "--thermal-topic",
                THERMAL_TOPIC,
                "--rgb-topic",
                "/kinect2/hd/image_colour",
            ],
        ]
        .concat(),
    );
    assert!(
        e.contains("no colour topic /kinect2/hd/image_colour")
            && e.contains("--rgb-topic")
            && e.contains("/kinect2/hd/image_color (sensor_msgs/Image, 8 messages)")
            && e.contains("/kinect2/sd/camera_info (sensor_msgs/CameraInfo, 8 messages)"),
        "{e}"
    );
    // The thermal mask without a thermal topic says so.
    let e = fails(&base);
    assert!(
        e.contains("--thermal-topic") && e.contains("--no-thermal-mask"),
        "{e}"
    );
    // A bag file without --calibration.
    let e = fails(&["run", s(&bag), s(&out), "--thermal-topic", THERMAL_TOPIC]);
    assert!(e.contains("--calibration"), "{e}");
    // Images of another size than the calibration's.
    let wrong = f.dir.join("wrong-size.yaml");
    let text = std::fs::read_to_string(&calibration).unwrap();
    let rgb_width = text.lines().find(|l| l.starts_with("rgb_width:")).unwrap();
    std::fs::write(&wrong, text.replace(rgb_width, "rgb_width: 1000")).unwrap();
    let e = fails(&[
        "run",
        s(&bag),
        s(&out),
        "--calibration",
        s(&wrong),
        "--thermal-topic",
        THERMAL_TOPIC,
        "-q",
    ]);
    assert!(
        e.contains("topic /kinect2/hd/image_color, message 0: image is 1440x810, the calibration says 1000x810"),
        "{e}"
    );
    // Depth without a unit (mono16) is refused, naming the topic and the message.
    let mono16 = f.dir.join("mono16.bag");
    seq2bag(
        &f.seq,
        &mono16,
        &[
            "--format",
            "ros1",
            "--frames",
            "4",
            "--depth",
            "mono16",
            "--thermal-topic",
            THERMAL_TOPIC,
        ],
    );
    let e = fails(&[
        "run",
        s(&mono16),
        s(&out),
        "--calibration",
        s(&calibration),
        "--thermal-topic",
        THERMAL_TOPIC,
        "-q",
    ]);
    assert!(
        e.contains("topic /kinect2/sd/image_depth_rect, message 0:")
            && e.contains("mono16")
            && e.contains("no unit"),
        "{e}"
    );
    // No CameraInfo, but a calibration asked for.
    let bare = f.dir.join("no-info.bag");
    seq2bag(
        &f.seq,
        &bare,
        &[
            "--format",
            "ros1",
            "--frames",
            "4",
            "--no-camera-info",
            "--thermal-topic",
            THERMAL_TOPIC,
        ],
    );
    let e = fails(&[
        "import",
        s(&bare),
        s(&f.dir.join("imp-bad")),
        "--write-calibration",
        "-q",
    ]);
    assert!(
        e.contains("no sensor_msgs/CameraInfo message on /kinect2/hd/camera_info")
            && e.contains("/kinect2/sd/image_depth_rect (sensor_msgs/Image, 4 messages)"),
        "{e}"
    );
    // Not a bag at all, and a truncated header.
    let junk = f.dir.join("junk.bag");
    std::fs::write(&junk, b"#ROSBAG V2.0\n\x10\x00").unwrap();
    let e = fails(&["bag", "info", s(&junk)]);
    assert!(e.contains("junk.bag") && e.contains("bag header"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    for p in [&bag, &mono16, &bare, &junk] {
        let _ = std::fs::remove_file(p);
    }
}

#[test]
fn calibration_skeleton_and_info_from_camera_info() {
    let f = fixture();
    let truth = rdhslam::core::Rig::read(&f.seq.join("calibration.yaml")).unwrap();
    for (name, extra) in [
        ("pb", &["--format", "db3"][..]),
        (
            "rp",
            &["--format", "ros1", "--rational", "--compression", "lz4"][..],
        ),
    ] {
        let bag = f.dir.join(format!("cal-{name}"));
        seq2bag(
            &f.seq,
            &bag,
            &[extra, &["--frames", "6", "--thermal-topic", THERMAL_TOPIC]].concat(),
        );
        let seq = f.dir.join(format!("imported-cal-{name}"));
        let o = rdhslam(&[
            "import",
            s(&bag),
            s(&seq),
            "--write-calibration",
            "--thermal-topic",
            THERMAL_TOPIC,
        ]);
        let said = String::from_utf8_lossy(&o.stdout);
        assert!(said.contains("6 rgb (/kinect2/hd/image_color)"), "{said}");
        let text = std::fs::read_to_string(seq.join("calibration.yaml")).unwrap();
        assert!(
            text.starts_with("%YAML:1.0\n# Skeleton") && text.contains("PLACEHOLDERS"),
            "{text}"
        );
        let rig = rdhslam::core::Rig::read(&seq.join("calibration.yaml")).unwrap();
        // Colour: unrectified, so K and the distortion as recorded (rational with zero
        // denominator terms is fitted exactly).
        assert_eq!(
            (rig.rgb.width, rig.rgb.height),
            (truth.rgb.width, truth.rgb.height)
        );
        assert!(
            (rig.rgb.fx - truth.rgb.fx).abs() < 1e-9 && (rig.rgb.cy - truth.rgb.cy).abs() < 1e-9
        );
        let (a, b) = (
            rig.rgb.distortion.to_array(),
            truth.rgb.distortion.to_array(),
        );
        assert!(
            a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-7),
            "{a:?} vs {b:?}"
        );
        // Depth on a _rect topic: the projection, no distortion.
        assert!(rig.depth.distortion.is_zero() && (rig.depth.fx - truth.depth.fx).abs() < 1e-9);
        let t = rig.thermal.unwrap();
        assert_eq!(
            (t.camera.width, t.camera.height),
            (
                truth.thermal.unwrap().camera.width,
                truth.thermal.unwrap().camera.height
            )
        );
        let placeholder = rig.rgb_from_depth;
        assert!(
            placeholder.translation.vector.norm() < 1e-12 && placeholder.rotation.angle() < 1e-9
        );
        let info = rdhslam(&["bag", "info", s(&bag), "--json"]);
        let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
        let topics = info["topics"].as_array().unwrap();
        let rgb = topics
            .iter()
            .find(|t| t["name"] == "/kinect2/hd/image_color")
            .unwrap();
        assert_eq!(rgb["count"], 6);
        assert_eq!(rgb["encodings"][0], "bgr8");
        assert_eq!(rgb["sizes"][0], "1440x810");
        let rate = rgb["rate_hz"].as_f64().unwrap();
        assert!((rate - 30.0).abs() < 1.5, "{rate} Hz");
        let depth = topics
            .iter()
            .find(|t| t["name"] == "/kinect2/sd/image_depth_rect")
            .unwrap();
        assert_eq!(
            (depth["encodings"][0].as_str(), depth["sizes"][0].as_str()),
            (Some("16UC1"), Some("384x318"))
        );
        let _ = std::fs::remove_dir_all(&seq);
        let _ = std::fs::remove_dir_all(&bag);
        let _ = std::fs::remove_file(&bag);
    }
}

#[test]
fn reading_memory_does_not_grow_with_the_bag_length() {
    let f = fixture();
    // (peak resident bytes, bag bytes, frames) of `bag frames` on 40 frames looped `loops` times.
    let measure = |loops: &str| -> (u64, u64, u64) {
        let bag = f.dir.join(format!("mem-{loops}.bag"));
        seq2bag(
            &f.seq,
            &bag,
            &[
                "--format",
                "ros1",
                "--frames",
                "30",
                "--loops",
                loops,
                "--thermal-topic",
                THERMAL_TOPIC,
            ],
        );
        let o = rdhslam(&[
            "bag",
            "frames",
            s(&bag),
            "--thermal-topic",
            THERMAL_TOPIC,
            "--json",
        ]);
        let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let size = std::fs::metadata(&bag).unwrap().len();
        let _ = std::fs::remove_file(&bag);
        (
            j["peak_rss_bytes"].as_u64().unwrap(),
            size,
            j["bag"]["frames"].as_u64().unwrap(),
        )
    };
    let (one, size_one, frames_one) = measure("1");
    let (four, size_four, frames_four) = measure("4");
    println!(
        "peak RSS reading {frames_one} frames ({:.0} MB bag): {:.1} MB; {frames_four} frames ({:.0} MB bag): {:.1} MB",
        size_one as f64 / 1e6,
        one as f64 / 1e6,
        size_four as f64 / 1e6,
        four as f64 / 1e6
    );
    assert_eq!(frames_four, 4 * frames_one);
    assert!(size_four > 3 * size_one);
    // A reader that held the bag would grow by the three extra copies (over 300 MB here).
    assert!(
        four <= one + one / 10 + 4_000_000,
        "peak RSS {one} -> {four} bytes"
    );
}

#[test]
fn radiometric_mono16_thermal_gives_the_folder_trajectory_and_needs_the_declared_encoding() {
    let f = fixture();
    let dir = f.dir.join("radiometric");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let seq = rendered(
        "walking_xyz",
        40,
        &["--scale", SCALE, "--thermal", "radiometric16"],
    );
    let calibration = seq.join("calibration.yaml");
    let folder_run = dir.join("run-folder");
    run(&seq, &folder_run, &[]);
    let want = trajectory(&folder_run);
    // The paper rig's narrow thermal view sees the walkers in some frames only.
    let shares = |out: &Path| -> Vec<f64> {
        run_json(out)["per_frame"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p["person_share"].as_f64().unwrap())
            .collect()
    };
    let want_shares = shares(&folder_run);
    let masked = want_shares.iter().filter(|&&p| p > 0.01).count();
    assert!(
        masked >= 5,
        "the radiometric folder run masked people in {masked} of 40 frames"
    );

    // FLIR's drivers publish radiometric counts as mono16: they stay counts through the bag.
    let bag = dir.join("radiometric.bag");
    seq2bag(
        &seq,
        &bag,
        &["--format", "ros1", "--thermal-topic", THERMAL_TOPIC],
    );
    let flags = [
        "--calibration",
        s(&calibration),
        "--thermal-topic",
        THERMAL_TOPIC,
    ];
    let out = dir.join("run-bag");
    run(&bag, &out, &flags);
    assert_eq!(shares(&out), want_shares, "the mono16 bag's masks");
    assert!(
        trajectory(&out) == want,
        "the mono16 bag's run is not the radiometric folder run's trajectory"
    );
    let imported = dir.join("imported");
    rdhslam(&[&["import", s(&bag), s(&imported), "-q"][..], &flags].concat());
    let first = std::fs::read_dir(imported.join("thermal"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .min()
        .unwrap();
    let decoded = image::open(&first).unwrap();
    assert_eq!(
        decoded.color(),
        image::ColorType::L16,
        "{}: import must keep the 16-bit counts",
        first.display()
    );
    let out = dir.join("run-imported");
    run(&imported, &out, &[]);
    assert!(
        trajectory(&out) == want,
        "the imported mono16 bag's run is not the radiometric folder run's trajectory"
    );

    // An 8-bit thermal stream under a radiometric calibration is refused, naming the topic.
    let grey = dir.join("grey.bag");
    seq2bag(
        &f.seq,
        &grey,
        &[
            "--format",
            "ros1",
            "--thermal-topic",
            THERMAL_TOPIC,
            "--frames",
            "5",
        ],
    );
    let e = fails(
        &[
            &["run", s(&grey), s(&dir.join("run-grey"))][..],
            &RUN_FLAGS,
            &flags,
        ]
        .concat(),
    );
    assert!(
        e.contains(THERMAL_TOPIC) && e.contains("radiometric16") && e.contains("mono8"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
