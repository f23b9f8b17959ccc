//! Properties of scenario loading and of short runs:
//!
//! (a) parsing plus validation never panics, on arbitrary text and on random mutations of
//!     `scenarios/paper-smo.toml` (a number replaced by any f64, a line deleted or duplicated):
//!     the answer is a scenario or an error that names its field, and a scenario that passes
//!     validation always builds its closed loops; through the binary, the answer is exit code 0
//!     or exit code 2 with one `error:` line;
//! (b) for parameter sets near the paper's, a 2-step true-state run never panics and every
//!     number in its step records is finite.
//!
//! Case counts keep the file under a few seconds in release mode.

use biped_core::robots::three_link::StateVector;
use biped_core::scenario::{FeedbackKind, Scenario};
use biped_core::simulate::{SimHooks, StepRecord};
use nalgebra::Vector2;
use proptest::prelude::*;
use proptest::test_runner::Config;
use std::path::Path;

fn paper_smo_toml() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper-smo.toml"))
        .unwrap()
}

/// `BIPED_FUZZ_SCALE=N` multiplies every case count, for long local fuzzing runs (CI runs the
/// default counts, a few seconds).
fn config(cases: u32) -> Config {
    let scale: u32 = std::env::var("BIPED_FUZZ_SCALE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    Config {
        cases: cases.saturating_mul(scale.max(1)),
        // Keep failures in the test's output, not in files beside the sources.
        failure_persistence: None,
        ..Config::default()
    }
}

/// Byte ranges of the numeric literals of a TOML text (keys such as `lambda_m2` excluded).
fn number_spans(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let prev_ok =
            i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_' || b[i - 1] == b'.');
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'-' && i + 1 < b.len() && b[i + 1].is_ascii_digit());
        if prev_ok && starts {
            let mut j = i + 1;
            while j < b.len() && (b[j].is_ascii_digit() || b"._eE+-".contains(&b[j])) {
                j += 1;
            }
            spans.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    spans
}

/// An f64 as a TOML literal (`nan`, `inf` and `-inf` are valid TOML floats).
fn toml_float(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v == f64::INFINITY {
        "inf".into()
    } else if v == f64::NEG_INFINITY {
        "-inf".into()
    } else {
        format!("{v:?}")
    }
}

/// A replacement for a number of the file.
#[derive(Clone, Debug)]
enum NewValue {
    /// This value.
    Absolute(f64),
    /// The old value times this factor (lands near the validity boundaries).
    Scaled(f64),
    /// This value written as a TOML integer.
    Integer(i64),
}

/// One edit of the file; indices are taken modulo the number of numbers or lines.
#[derive(Clone, Debug)]
enum Mutation {
    Replace(usize, NewValue),
    DeleteLine(usize),
    DuplicateLine(usize),
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => any::<f64>(),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(-1e300),
        1 => Just(0.0),
        1 => Just(-0.0),
        2 => -1e3..1e3f64,
        1 => -1e-6..1e-6f64,
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let value = prop_oneof![
        4 => any_f64().prop_map(NewValue::Absolute),
        3 => (-2.0..2.0f64).prop_map(NewValue::Scaled),
        1 => any::<i64>().prop_map(NewValue::Integer),
    ];
    prop_oneof![
        4 => (any::<usize>(), value).prop_map(|(i, v)| Mutation::Replace(i, v)),
        1 => any::<usize>().prop_map(Mutation::DeleteLine),
        1 => any::<usize>().prop_map(Mutation::DuplicateLine),
    ]
}

fn apply(text: &str, m: &Mutation) -> String {
    match m {
        Mutation::Replace(i, v) => {
            let spans = number_spans(text);
            let (a, b) = spans[i % spans.len()];
            let new = match v {
                NewValue::Absolute(x) => toml_float(*x),
                NewValue::Scaled(f) => {
                    let old: f64 = text[a..b].replace('_', "").parse().unwrap_or(1.0);
                    toml_float(old * f)
                }
                NewValue::Integer(n) => n.to_string(),
            };
            format!("{}{}{}", &text[..a], new, &text[b..])
        }
        Mutation::DeleteLine(i) | Mutation::DuplicateLine(i) => {
            let mut lines: Vec<&str> = text.lines().collect();
            let k = i % lines.len();
            if matches!(m, Mutation::DeleteLine(_)) {
                lines.remove(k);
            } else {
                lines.insert(k, lines[k]);
            }
            lines.join("\n") + "\n"
        }
    }
}

fn mutated_paper_smo() -> impl Strategy<Value = String> {
    prop::collection::vec(mutation(), 1..4).prop_map(|ms| {
        let mut text = paper_smo_toml();
        for m in &ms {
            text = apply(&text, m);
        }
        text
    })
}

/// TOML-looking text: keys, tables, numbers and strings of the scenario format, jumbled.
fn toml_like() -> impl Strategy<Value = String> {
    let token = prop_oneof![
        Just("name = \"x\"\n".to_string()),
        Just("[initial]\n".to_string()),
        Just("true = [-1.53, 1.53, -0.05, -2.9374, -2.4033, -0.6283]\n".to_string()),
        Just("estimate = [-1.5, 1.5, 0.0, -2.8798, -2.3562, -0.5236]\n".to_string()),
        Just("[model]\n".to_string()),
        Just("[gait]\n".to_string()),
        Just("[controller]\n".to_string()),
        Just("[simulation.sensor]\n".to_string()),
        Just("[observer.smo.singularity]\n".to_string()),
        Just("kind = \"prop2\"\n".to_string()),
        Just("epsilon_scaling = \"literal\"\n".to_string()),
        (
            prop::sample::select(vec![
                "m1",
                "l1",
                "s1",
                "i3",
                "g",
                "alpha",
                "epsilon",
                "delta2f",
                "psi_d",
                "d_min",
                "threshold",
                "encoder_counts",
                "noise_std",
                "sample_rate",
                "lambda_M2",
            ]),
            any_f64()
        )
            .prop_map(|(k, v)| format!("{k} = {}\n", toml_float(v))),
        "[a-z_\\[\\]=.\"' ,0-9\n#-]{0,20}",
    ];
    prop::collection::vec(token, 0..12).prop_map(|t| t.concat())
}

/// Parses and validates like the CLI; panics only if a property fails.
fn parse_and_validate(text: &str) {
    let Ok(sc) = toml::from_str::<Scenario>(text) else {
        return;
    };
    match sc.validate() {
        Ok(()) => {
            for kind in [
                FeedbackKind::TrueState,
                FeedbackKind::SMO,
                FeedbackKind::STEP_BY_STEP,
            ] {
                if let Err(e) = sc.closed_loop(kind) {
                    panic!("a validated scenario does not build its {kind:?} loop: {e}");
                }
            }
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(
                msg.starts_with("invalid ") && msg.matches('`').count() >= 2,
                "the message does not name its field: {msg}"
            );
        }
    }
}

/// Runs `biped inspect --config` on the text: exit code 0, or 2 with one `error:` line.
fn through_the_binary(text: &str) -> Result<(), TestCaseError> {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), text).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_biped"))
        .current_dir(dir.path())
        .args([
            "inspect",
            "--config",
            "s.toml",
            "--q=-2.8798,-2.3562,-0.5236",
            "--qdot=-1.5,1.5,0",
            "--json",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    match out.status.code() {
        Some(0) => prop_assert!(stderr.is_empty(), "stderr on success: {stderr}"),
        Some(2) => {
            prop_assert_eq!(stderr.lines().count(), 1, "stderr: {}", stderr);
            prop_assert!(stderr.starts_with("error: "), "stderr: {}", stderr);
        }
        c => prop_assert!(false, "exit code {:?}, stderr: {}", c, stderr),
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(4096))]

    #[test]
    fn arbitrary_text_never_panics(text in any::<String>()) {
        parse_and_validate(&text);
    }

    #[test]
    fn toml_like_text_never_panics(text in toml_like()) {
        parse_and_validate(&text);
    }

    #[test]
    fn mutated_paper_file_never_panics(text in mutated_paper_smo()) {
        parse_and_validate(&text);
    }
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn the_binary_answers_0_or_2_on_mutated_files(text in mutated_paper_smo()) {
        through_the_binary(&text)?;
    }

    #[test]
    fn the_binary_answers_0_or_2_on_toml_like_text(text in toml_like()) {
        through_the_binary(&text)?;
    }
}

/// Keeps the step records (and no samples).
#[derive(Default)]
struct Steps(Vec<StepRecord<StateVector>>);
impl SimHooks<StateVector, Vector2<f64>> for Steps {
    fn step(&mut self, r: &StepRecord<StateVector>) {
        self.0.push(r.clone());
    }
}

/// Paths of the numbers that are not finite in a record (serde_json writes NaN and ±inf as
/// `null`; the only fields allowed to be `null` are the optional times).
fn non_finite_fields(r: &StepRecord<StateVector>) -> Vec<String> {
    // `null` where the quantity does not apply (docs/conventions.md, "What does not apply").
    const OPTIONAL: [&str; 6] = [
        "max_abs_torque",
        "psi_error_at_impact",
        "dpsi_error_at_impact",
        "observer_converged_at",
        "controller_converged_at",
        "switched_at",
    ];
    let v = serde_json::to_value(r).unwrap();
    let mut bad = Vec::new();
    fn walk(path: String, v: &serde_json::Value, bad: &mut Vec<String>, optional: &[&str]) {
        match v {
            serde_json::Value::Null if !optional.contains(&path.as_str()) => bad.push(path),
            serde_json::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    walk(format!("{path}[{i}]"), x, bad, optional);
                }
            }
            serde_json::Value::Object(o) => {
                for (k, x) in o {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    walk(p, x, bad, optional);
                }
            }
            _ => {}
        }
    }
    walk(String::new(), &v, &mut bad, &OPTIONAL);
    bad
}

/// The paper's scenario with masses within ±20 %, lengths within ±10 % (both legs alike, as
/// the model requires: their length, mass and centre of mass vary together) and the initial
/// true state within ±0.05 of the paper's.
fn near_paper() -> impl Strategy<Value = Scenario> {
    (
        (0.8..1.2f64, 0.8..1.2f64).prop_map(|(leg, torso)| [leg, leg, torso]),
        (0.9..1.1f64, 0.9..1.1f64),
        (0.9..1.1f64, 0.9..1.1f64).prop_map(|(leg, torso)| [leg, leg, torso]),
        prop::array::uniform6(-0.05..0.05f64),
    )
        .prop_map(|(mass, (leg, torso), com, dx)| {
            let mut sc = Scenario::paper_smo();
            let p = &mut sc.model;
            p.m1 *= mass[0];
            p.m2 *= mass[1];
            p.m3 *= mass[2];
            p.l1 *= leg;
            p.l2 *= leg;
            p.l3 *= torso;
            p.s1 *= com[0];
            p.s2 *= com[1];
            p.s3 *= com[2];
            for (x, d) in sc.initial.true_state.iter_mut().zip(dx) {
                *x += d;
            }
            sc.simulation.max_step_duration = 2.0;
            sc
        })
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn two_steps_near_the_paper_report_finite_numbers(sc in near_paper()) {
        let mut lp = sc.closed_loop(FeedbackKind::TrueState).unwrap();
        let mut steps = Steps::default();
        let summary = lp.run(&sc.initial_true().to_vector(), 2, &mut steps);
        prop_assert!(summary.steps_completed <= 2);
        prop_assert_eq!(summary.steps_completed, steps.0.len());
        for r in &steps.0 {
            let bad = non_finite_fields(r);
            prop_assert!(bad.is_empty(), "step {}: non-finite {:?} ({:?})", r.index, bad, summary.outcome);
            // On the true state there is no estimate: its errors do not apply; the robot is
            // actuated, so its largest torque does.
            prop_assert!(r.orientation_errors().is_none() && r.observer_converged_at.is_none());
            prop_assert!(r.max_abs_torque.is_some_and(f64::is_finite));
            prop_assert!(r.duration > 0.0 && r.duration <= 2.0 + 1e-9, "duration {}", r.duration);
        }
    }
}
