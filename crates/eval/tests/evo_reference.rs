//! Agreement with the real evo: every run recorded in `fixtures/evo_reference.json` (made by
//! `fixtures/make_evo_reference.py` with the evo version stored in that file) is recomputed
//! here and must agree to 1e-6 m in every statistic and every per-pose / per-pair error, with
//! the same timestamps, the same number of values and, where evo reports it, the same
//! alignment.
//!
//! Fixtures: the real 7-Scenes ground truth (50 poses) with an estimate made from it by a
//! known rigid transform, noise, timestamp jitter, missing and extra poses; a synthetic
//! figure-eight with Sim(3) offset and scale drift, estimate sparser than the reference; a
//! synthetic circle at half scale, estimate denser than the reference, with a 0.5 s clock
//! offset (`--t_offset -0.5`).

#![allow(clippy::unwrap_used)] // a test may panic on failure

use rdh_core::pose::Trajectory;
use rdh_core::tum::read_tum;
use rdh_eval::{
    ape, rpe, AlignMode, ApeOptions, AssociationOptions, Delta, ErrorStats, RpeOptions,
};
use serde_json::Value;
use std::path::PathBuf;

const TOL: f64 = 1e-6;

thread_local! {
    /// The largest deviation from evo seen so far in this thread (for the report printed at
    /// the end of the test).
    static WORST: std::cell::Cell<f64> = const { std::cell::Cell::new(0.0) };
}

fn note(diff: f64) {
    WORST.with(|w| w.set(w.get().max(diff)));
}

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

fn load_reference() -> Value {
    let text = std::fs::read_to_string(fixtures().join("evo_reference.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn load_trajectory(name: &str) -> Trajectory {
    read_tum(&fixtures().join(name)).unwrap()
}

/// The evo command-line flags of one run, parsed into our options.
struct Flags {
    association: AssociationOptions,
    align: AlignMode,
    delta: Delta,
    all_pairs: bool,
    pairs_from_reference: bool,
}

fn parse_flags(flags: &[Value]) -> Flags {
    let flags: Vec<&str> = flags.iter().map(|f| f.as_str().unwrap()).collect();
    let mut association = AssociationOptions::default();
    let (mut align, mut scale, mut origin) = (false, false, false);
    let mut delta_value = 1.0;
    let mut metres = false;
    let mut all_pairs = false;
    let mut pairs_from_reference = false;
    let mut i = 0;
    while i < flags.len() {
        match flags[i] {
            "-a" => align = true,
            "-s" => scale = true,
            "--align_origin" => origin = true,
            "--all_pairs" => all_pairs = true,
            "--pairs_from_reference" => pairs_from_reference = true,
            "--t_offset" => {
                i += 1;
                association.offset_2 = flags[i].parse().unwrap();
            }
            "--t_max_diff" => {
                i += 1;
                association.max_diff = flags[i].parse().unwrap();
            }
            "--delta" => {
                i += 1;
                delta_value = flags[i].parse().unwrap();
            }
            "--delta_unit" => {
                i += 1;
                metres = match flags[i] {
                    "m" => true,
                    "f" => false,
                    other => panic!("unsupported delta unit {other}"),
                };
            }
            other => panic!("unsupported evo flag {other}"),
        }
        i += 1;
    }
    let align = match (align, scale, origin) {
        (false, false, false) => AlignMode::None,
        (true, false, false) => AlignMode::Se3,
        (true, true, false) => AlignMode::Sim3,
        (false, true, false) => AlignMode::ScaleOnly,
        (false, false, true) => AlignMode::Origin,
        _ => panic!("unsupported flag combination {flags:?}"),
    };
    let delta = if metres {
        Delta::Metres(delta_value)
    } else {
        Delta::Frames(delta_value as usize)
    };
    Flags {
        association,
        align,
        delta,
        all_pairs,
        pairs_from_reference,
    }
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn check_stats(what: &str, ours: &ErrorStats, evo: &Value) {
    let pairs = [
        ("rmse", ours.rmse),
        ("mean", ours.mean),
        ("median", ours.median),
        ("max", ours.max),
        ("min", ours.min),
        ("std", ours.std),
        ("sse", ours.sse),
    ];
    for (name, value) in pairs {
        let reference = evo[name].as_f64().unwrap();
        // sse is a sum of squares over up to a few hundred values: compare relatively.
        let tol = if name == "sse" {
            TOL * reference.abs().max(1.0)
        } else {
            TOL
        };
        if name != "sse" {
            note((value - reference).abs());
        }
        assert!(
            (value - reference).abs() <= tol,
            "{what}: {name} = {value}, evo says {reference} (diff {:e})",
            (value - reference).abs()
        );
    }
}

fn check_arrays(what: &str, errors: &[f64], stamps: &[f64], run: &Value) {
    let evo_errors = numbers(&run["error_array"]);
    let evo_stamps = numbers(&run["timestamps"]);
    assert_eq!(errors.len(), evo_errors.len(), "{what}: number of errors");
    for (k, (a, b)) in errors.iter().zip(&evo_errors).enumerate() {
        note((a - b).abs());
        assert!(
            (a - b).abs() <= TOL,
            "{what}: error {k} = {a}, evo says {b}"
        );
    }
    assert_eq!(stamps.len(), evo_stamps.len(), "{what}: number of stamps");
    for (k, (a, b)) in stamps.iter().zip(&evo_stamps).enumerate() {
        assert!(
            (a - b).abs() <= 1e-9,
            "{what}: stamp {k} = {a}, evo says {b}"
        );
    }
}

fn check_alignment(what: &str, align: AlignMode, ours: Option<rdh_eval::Alignment>, run: &Value) {
    let Some(evo) = run.get("alignment_transformation_sim3") else {
        assert!(ours.is_none(), "{what}: evo used no alignment");
        return;
    };
    let ours = ours.unwrap_or_else(|| panic!("{what}: evo aligned, we did not"));
    let rows: Vec<Vec<f64>> = evo.as_array().unwrap().iter().map(numbers).collect();
    if align == AlignMode::ScaleOnly {
        // evo reports the full Sim(3) fit but applies only its scale: compare the scale,
        // det(s R) = s^3.
        let m = nalgebra::Matrix3::from_fn(|r, c| rows[r][c]);
        let scale = m.determinant().cbrt();
        assert!(
            (ours.scale - scale).abs() <= TOL,
            "{what}: scale {} vs {scale}",
            ours.scale
        );
        return;
    }
    let m = ours.matrix();
    for (r, row) in rows.iter().enumerate() {
        for (c, value) in row.iter().enumerate() {
            assert!(
                (m[(r, c)] - value).abs() <= TOL,
                "{what}: alignment[{r}][{c}] = {}, evo says {value}",
                m[(r, c)]
            );
        }
    }
}

#[test]
fn agrees_with_evo() {
    let reference = load_reference();
    let version = reference["evo_version"].as_str().unwrap();
    assert!(
        version.trim_start_matches('v').starts_with("1."),
        "evo {version}"
    );
    let cases = reference["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 3);
    let mut runs_checked = 0;
    for case in cases {
        let name = case["name"].as_str().unwrap();
        let gt = load_trajectory(case["reference"].as_str().unwrap());
        let est = load_trajectory(case["estimate"].as_str().unwrap());
        for run in case["runs"].as_array().unwrap() {
            let tool = run["tool"].as_str().unwrap();
            let flags = parse_flags(run["flags"].as_array().unwrap());
            let what = format!("{name}: {tool} {}", run["flags"]);
            match tool {
                "evo_ape" => {
                    let options = ApeOptions {
                        association: flags.association,
                        align: flags.align,
                    };
                    let r = ape(&gt, &est, &options).unwrap_or_else(|e| panic!("{what}: {e}"));
                    check_stats(&what, &r.stats, &run["stats"]);
                    let errors: Vec<f64> = r.errors.iter().map(|e| e.error).collect();
                    let stamps: Vec<f64> = r.errors.iter().map(|e| e.timestamp).collect();
                    check_arrays(&what, &errors, &stamps, run);
                    check_alignment(&what, flags.align, r.alignment, run);
                }
                "evo_rpe" => {
                    let options = RpeOptions {
                        association: flags.association,
                        align: flags.align,
                        delta: flags.delta,
                        all_pairs: flags.all_pairs,
                        pairs_from_reference: flags.pairs_from_reference,
                        ..Default::default()
                    };
                    let r = rpe(&gt, &est, &options).unwrap_or_else(|e| panic!("{what}: {e}"));
                    check_stats(&what, &r.stats, &run["stats"]);
                    let errors: Vec<f64> = r.pairs.iter().map(|p| p.error).collect();
                    let stamps: Vec<f64> = r.pairs.iter().map(|p| p.to_timestamp).collect();
                    check_arrays(&what, &errors, &stamps, run);
                    check_alignment(&what, flags.align, r.alignment, run);
                    if let Delta::Metres(d) = flags.delta {
                        let drift = r.drift_per_metre.unwrap();
                        assert!(
                            (drift.rmse - r.stats.rmse / d).abs() < 1e-12,
                            "{what}: drift"
                        );
                    } else {
                        assert!(r.drift_per_metre.is_none());
                    }
                }
                other => panic!("unknown tool {other}"),
            }
            runs_checked += 1;
        }
    }
    // 3 cases x (5 APE + 8 RPE) runs.
    assert_eq!(runs_checked, 39);
    eprintln!(
        "agreement with evo {version}: largest deviation {:e} m over {runs_checked} runs",
        WORST.with(|w| w.get())
    );
}

#[test]
fn the_fixtures_exercise_what_they_claim() {
    // The 7-Scenes estimate misses 3 poses and has one extra: 47 associations.
    let gt = load_trajectory("7scenes_gt.txt");
    let est = load_trajectory("7scenes_est.txt");
    assert_eq!((gt.len(), est.len()), (50, 48));
    let a = rdh_eval::associate(&gt, &est, &AssociationOptions::default()).unwrap();
    assert_eq!(a.len(), 47);
    // The circle's estimate clock is 0.5 s ahead: with the offset every reference pose
    // associates; without it the first 0.5 s of the reference cannot.
    let gt = load_trajectory("circle_gt.txt");
    let est = load_trajectory("circle_est.txt");
    assert_eq!((gt.len(), est.len()), (150, 450));
    let with_offset = AssociationOptions {
        offset_2: -0.5,
        ..Default::default()
    };
    assert_eq!(
        rdh_eval::associate(&gt, &est, &with_offset).unwrap().len(),
        150
    );
    assert_eq!(
        rdh_eval::associate(&gt, &est, &AssociationOptions::default())
            .unwrap()
            .len(),
        145
    );
}
