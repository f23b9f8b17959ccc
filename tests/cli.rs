//! CLI tests of the `biped` binary: every bad input is refused with exit code 2, one exact
//! `error: ...` line that names the field, the value and the reason, and no output written;
//! the good paths give the documented JSON and files, deterministically.

use assert_cmd::Command;
use biped_core::scenario::Scenario;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The binary, run in `dir`.
fn biped(dir: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_biped"));
    c.current_dir(dir);
    c
}

/// A file of the repository.
fn repo_file(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn paper_smo_toml() -> String {
    std::fs::read_to_string(repo_file("scenarios/paper-smo.toml")).unwrap()
}

/// `scenarios/paper-smo.toml` with `key` of `[table]` set to `value` (the key is added to the
/// table if it is not there; `table = ""` is the top level).
fn patched(table: &str, key: &str, value: &str) -> String {
    let text = paper_smo_toml();
    let lines: Vec<&str> = text.lines().collect();
    let start = if table.is_empty() {
        0
    } else {
        let header = format!("[{table}]");
        lines
            .iter()
            .position(|l| l.trim() == header)
            .unwrap_or_else(|| panic!("no table {header} in scenarios/paper-smo.toml"))
            + 1
    };
    let end = lines[start..]
        .iter()
        .position(|l| l.trim_start().starts_with('['))
        .map_or(lines.len(), |i| start + i);
    let new_line = format!("{key} = {value}");
    let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    match (start..end).find(|&i| {
        lines[i]
            .split_once('=')
            .is_some_and(|(k, _)| k.trim() == key)
    }) {
        Some(i) => out[i] = new_line,
        None => out.insert(start, new_line),
    }
    out.join("\n") + "\n"
}

/// Lines 1-4 of a small scenario file (the only required keys); a case appends to it, so the
/// line numbers in parse errors are stable.
const MINIMAL: &str = "name = \"bad\"
[initial]
true = [-1.53, 1.53, -0.05, -2.9374, -2.4033, -0.6283]
estimate = [-1.5, 1.5, 0.0, -2.8798, -2.3562, -0.5236]
";

/// One bad input: the arguments (`bad.toml` is the case's file, `out` its output directory,
/// both relative to a fresh temporary directory) and the exact first line of stderr.
struct Case {
    what: &'static str,
    file: Option<String>,
    args: Vec<&'static str>,
    error: String,
}

fn case(what: &'static str, file: Option<String>, args: &[&'static str], error: &str) -> Case {
    Case {
        what,
        file,
        args: args.to_vec(),
        error: error.to_string(),
    }
}

/// `simulate --config bad.toml` with a patched copy of the paper's scenario; `error` is the
/// message after `error: bad.toml: `.
fn bad_value(what: &'static str, table: &str, key: &str, value: &str, error: &str) -> Case {
    case(
        what,
        Some(patched(table, key, value)),
        &["simulate", "--config", "bad.toml", "--out", "out"],
        &format!("error: bad.toml: {error}"),
    )
}

/// `simulate --config bad.toml` with [`MINIMAL`] followed by `tail`.
fn bad_file(what: &'static str, tail: &str, error: &str) -> Case {
    case(
        what,
        Some(format!("{MINIMAL}{tail}")),
        &["simulate", "--config", "bad.toml", "--out", "out"],
        error,
    )
}

/// `simulate` of the built-in paper-smo scenario with extra arguments.
fn bad_args(what: &'static str, args: &[&'static str], error: &str) -> Case {
    let mut a = vec!["simulate", "--out", "out"];
    a.extend_from_slice(args);
    if !args.contains(&"--steps") {
        a.extend_from_slice(&["--steps", "2"]);
    }
    case(what, None, &a, error)
}

const MODEL_KEYS: &str = "`m1`, `m2`, `m3`, `l1`, `l2`, `l3`, `s1`, `s2`, `s3`, `i1`, `i2`, `i3`, `rotor_inertia`, `gear_ratio`, `torque_limit`, `g`";

fn bad_cases() -> Vec<Case> {
    let sc = "scenario `paper-smo`";
    vec![
        // The file itself.
        bad_file(
            "unknown key",
            "[model]\nmass1 = 3.0\n",
            &format!(
                "error: bad.toml:6:1: in `model`: unknown field `mass1`, expected one of {MODEL_KEYS}"
            ),
        ),
        bad_file(
            "unknown key in [initial]",
            "seed = 3\n",
            "error: bad.toml:5:1: in `initial`: unknown field `seed`, expected `true` or `estimate`",
        ),
        case(
            "unknown top-level key",
            Some(format!("seed = 3\n{MINIMAL}")),
            &["simulate", "--config", "bad.toml", "--out", "out"],
            "error: bad.toml:1:1: unknown field `seed`, expected one of `name`, `description`, `robot`, `feedback`, `model`, `gait`, `controller`, `simulation`, `initial`, `observer`, `plant`",
        ),
        bad_file(
            "wrong type",
            "[model]\nm1 = \"ten\"\n",
            "error: bad.toml:6:6: in `model.m1`: invalid type: string \"ten\", expected f64",
        ),
        bad_file(
            "wrong type: integer for a count given as a float",
            "[simulation.sensor]\nencoder_counts = 1.5\n",
            "error: bad.toml:6:18: in `simulation.sensor.encoder_counts`: invalid type: floating point `1.5`, expected u64",
        ),
        bad_file(
            "unknown variant",
            "[controller]\nepsilon_scaling = \"fast\"\n",
            "error: bad.toml:6:19: in `controller.epsilon_scaling`: unknown variant `fast`, expected one of `rate`, `literal`, `refs-squared`",
        ),
        case(
            "initial state of the wrong length",
            Some(MINIMAL.replace("-0.05, -2.9374, -2.4033, -0.6283]", "-0.05]")),
            &["simulate", "--config", "bad.toml", "--out", "out"],
            "error: bad.toml:3:8: in `initial.true`: invalid length 3, expected an array of length 6",
        ),
        case(
            "malformed TOML",
            Some("name = \"bad\"\n[initial\n".into()),
            &["simulate", "--config", "bad.toml", "--out", "out"],
            "error: bad.toml:2:9: unclosed table, expected `]`",
        ),
        bad_file(
            "duplicate table",
            "[initial]\n",
            "error: bad.toml:5:2: duplicate key",
        ),
        case(
            "missing config file",
            None,
            &["simulate", "--config", "missing.toml", "--out", "out"],
            "error: cannot read missing.toml: No such file or directory (os error 2)",
        ),
        // Model.
        bad_value(
            "negative mass",
            "model",
            "m3",
            "-16.3",
            "[model] invalid parameter `m3` = -16.3: must be > 0",
        ),
        bad_value(
            "zero length",
            "model",
            "l1",
            "0.0",
            "[model] invalid parameter `l1` = 0: must be > 0",
        ),
        bad_value(
            "zero inertia",
            "model",
            "i2",
            "0.0",
            "[model] invalid parameter `i2` = 0: must be > 0",
        ),
        bad_value(
            "negative inertia",
            "model",
            "i3",
            "-2.067",
            "[model] invalid parameter `i3` = -2.067: must be > 0",
        ),
        bad_value(
            "centre of mass outside its link",
            "model",
            "s1",
            "0.9",
            "[model] invalid parameter `s1` = 0.9: centre of mass outside leg 1: must be <= l1 = 0.8 m",
        ),
        bad_value(
            "legs of unequal length",
            "model",
            "l2",
            "0.7",
            "[model] invalid parameter `l2` = 0.7: must equal l1 = 0.8 m: the leg relabelling at impact (eqs. 4-6) assumes identical legs (asymmetric legs would swap at every step; period-two gaits with leg identity are not modelled)",
        ),
        bad_value(
            "legs of unequal mass",
            "model",
            "m2",
            "12.0",
            "[model] invalid parameter `m2` = 12: must equal m1 = 10 kg: the leg relabelling at impact (eqs. 4-6) assumes identical legs (asymmetric legs would swap at every step; period-two gaits with leg identity are not modelled)",
        ),
        bad_value(
            "legs with unequal centres of mass",
            "model",
            "s2",
            "0.3",
            "[model] invalid parameter `s2` = 0.3: must equal s1 = 0.279 m: the leg relabelling at impact (eqs. 4-6) assumes identical legs (asymmetric legs would swap at every step; period-two gaits with leg identity are not modelled)",
        ),
        bad_value(
            "legs of unequal inertia",
            "model",
            "i2",
            "0.5",
            "[model] invalid parameter `i2` = 0.5: must equal i1 = 0.4006 kg·m²: the leg relabelling at impact (eqs. 4-6) assumes identical legs (asymmetric legs would swap at every step; period-two gaits with leg identity are not modelled)",
        ),
        bad_value(
            "NaN in the file",
            "model",
            "m1",
            "nan",
            "[model] invalid parameter `m1` = NaN: must be finite",
        ),
        bad_value(
            "infinite gravity",
            "model",
            "g",
            "inf",
            "[model] invalid parameter `g` = inf: must be finite",
        ),
        // Gait.
        bad_value(
            "torso set point at horizontal",
            "gait",
            "psi_d",
            "1.5708",
            "[gait] invalid parameter `psi_d` = 1.5708: must be finite with |psi_d| < pi/2 modulo 2 pi (an upright torso)",
        ),
        bad_value(
            "backward step",
            "gait",
            "delta2f",
            "-3.1",
            "[gait] invalid parameter `delta2f` = -3.1: gives the swing leg's angle at impact delta2f + psi_d + pi = -0.4820 rad (modulo 2 pi), which must lie in (0, pi/2) rad (this would be a backward step)",
        ),
        bad_value(
            "swing leg above horizontal",
            "gait",
            "delta2f",
            "-0.5",
            "[gait] invalid parameter `delta2f` = -0.5: gives the swing leg's angle at impact delta2f + psi_d + pi = 2.1180 rad (modulo 2 pi), which must lie in (0, pi/2) rad (this would be a swing leg at or above horizontal)",
        ),
        bad_value(
            "step angle giving a backward step modulo 2 pi",
            "gait",
            "delta2f",
            "-3.5",
            "[gait] invalid parameter `delta2f` = -3.5: gives the swing leg's angle at impact delta2f + psi_d + pi = -0.8820 rad (modulo 2 pi), which must lie in (0, pi/2) rad (this would be a backward step)",
        ),
        // Controller.
        bad_value(
            "alpha = 0",
            "controller",
            "alpha",
            "0.0",
            "[controller] invalid controller parameter `alpha` = 0: must lie in (0, 1)",
        ),
        bad_value(
            "alpha = 1.5",
            "controller",
            "alpha",
            "1.5",
            "[controller] invalid controller parameter `alpha` = 1.5: must lie in (0, 1)",
        ),
        bad_value(
            "epsilon = 0",
            "controller",
            "epsilon",
            "0.0",
            "[controller] invalid controller parameter `epsilon` = 0: must be > 0 and finite",
        ),
        bad_value(
            "negative epsilon",
            "controller",
            "epsilon",
            "-20.0",
            "[controller] invalid controller parameter `epsilon` = -20: must be > 0 and finite",
        ),
        // Simulation.
        bad_value(
            "sample_rate = 0",
            "simulation",
            "sample_rate",
            "0.0",
            "[simulation] invalid parameter `sample_rate` = 0: must be > 0 Hz and finite",
        ),
        bad_value(
            "sample_rate absurdly high",
            "simulation",
            "sample_rate",
            "1e12",
            "[simulation] invalid parameter `sample_rate` = 1000000000000: must be at most 1e7 Hz (1000 times the paper's 10 kHz)",
        ),
        bad_value(
            "friction_velocity = 0 (the discontinuous Coulomb law that hung the integrator)",
            "simulation",
            "friction_velocity",
            "0.0",
            "[simulation] invalid parameter `friction_velocity` = 0: must be > 0 and at most 1 rad/s (the speed below which Coulomb friction is regularised)",
        ),
        bad_value(
            "an unbounded work budget",
            "simulation",
            "max_evaluations_per_second",
            "1e12",
            "[simulation] invalid parameter `max_evaluations_per_second` = 1000000000000: must lie in [1e4, 1e8] integrator evaluations per simulated second",
        ),
        bad_value(
            "max_step_duration absurdly long",
            "simulation",
            "max_step_duration",
            "1e9",
            "[simulation] invalid parameter `max_step_duration` = 1000000000: must be at most 100 s (the paper's steps last about 0.5 s)",
        ),
        bad_value(
            "negative friction",
            "simulation",
            "friction",
            "-0.5",
            "[simulation] invalid parameter `friction` = -0.5: must be >= 0 N.m and finite",
        ),
        bad_value(
            "zero tolerance",
            "simulation.tolerances",
            "rtol",
            "0.0",
            "[simulation] invalid parameter `tolerances.rtol` = 0: must be > 0 and finite",
        ),
        bad_value(
            "negative noise",
            "simulation.sensor",
            "noise_std",
            "-0.001",
            "[simulation.sensor] invalid parameter `noise_std` = -0.001: must be >= 0 and finite",
        ),
        bad_value(
            "encoder_counts = 0",
            "simulation.sensor",
            "encoder_counts",
            "0",
            "[simulation.sensor] invalid parameter `encoder_counts` = 0: must be >= 1 count per revolution",
        ),
        // Initial states.
        bad_value(
            "non-finite initial state",
            "initial",
            "true",
            "[nan, 1.53, -0.05, -2.9374, -2.4033, -0.6283]",
            "[initial] invalid initial true state component `ddelta1` = NaN: must be finite",
        ),
        bad_value(
            "an initial state with the hip below the ground",
            "initial",
            "true",
            "[0.0, 0.0, 0.0, 0.0, -2.3562, 0.0]",
            "invalid initial state component `true` = -0.8: puts the hip 0.800 m below the ground (the value is the hip's height, m)",
        ),
        // Observers.
        bad_value(
            "smo twisting gains: lambda_M <= 3 lambda_m",
            "observer.smo",
            "lambda_M2",
            "30.0",
            "[observer.smo] invalid observer gain `lambda_M2` = 30: the twisting algorithm needs lambda_M2 > 3 lambda_m2 = 30 (eq. 22)",
        ),
        bad_value(
            "smo singularity threshold",
            "observer.smo.singularity",
            "d_min",
            "0.0",
            "[observer.smo] invalid observer gain `singularity.d_min` = 0: must be > 0 and finite",
        ),
        bad_value(
            "step-by-step twisting gains: lambda_M <= 3 lambda_m",
            "observer.step_by_step.gains33",
            "lambda_M1",
            "5.0",
            "[observer.step_by_step] invalid observer gain `gains33.lambda_M1` = 5: the twisting algorithm needs gains33.lambda_M1 > 3 gains33.lambda_m1 = 6 (eq. 22)",
        ),
        bad_value(
            "step-by-step {4,2} twisting gains",
            "observer.step_by_step.gains42",
            "lambda_M5",
            "6.0",
            "[observer.step_by_step] invalid observer gain `gains42.lambda_M5` = 6: the twisting algorithm needs gains42.lambda_M5 > 3 gains42.lambda_m5 = 6 (eq. 22)",
        ),
        bad_value(
            "d_sw = 0",
            "observer.step_by_step",
            "d_sw",
            "0.0",
            "[observer.step_by_step] invalid observer gain `d_sw` = 0: must be > 0 and finite",
        ),
        bad_value(
            "negative d_sw",
            "observer.step_by_step",
            "d_sw",
            "-5.0",
            "[observer.step_by_step] invalid observer gain `d_sw` = -5: must be > 0 and finite",
        ),
        // Command-line arguments.
        bad_args(
            "--sample-rate 0",
            &["--sample-rate", "0"],
            "error: --sample-rate 0: must be a finite number > 0 (Hz)",
        ),
        bad_args(
            "--sample-rate too high",
            &["--sample-rate", "1e12"],
            &format!(
                "error: {sc}: [simulation] invalid parameter `sample_rate` = 1000000000000: must be at most 1e7 Hz (1000 times the paper's 10 kHz)"
            ),
        ),
        bad_args(
            "--friction NaN",
            &["--friction", "NaN"],
            "error: --friction NaN: must be a finite number >= 0",
        ),
        bad_args(
            "negative --noise",
            &["--noise=-0.01"],
            "error: --noise -0.01: must be a finite number >= 0",
        ),
        bad_args(
            "infinite --velocity-noise",
            &["--velocity-noise", "inf"],
            "error: --velocity-noise inf: must be a finite number >= 0",
        ),
        bad_args(
            "--encoder-counts 0",
            &["--encoder-counts", "0"],
            "error: --encoder-counts 0: must be >= 1",
        ),
        bad_args(
            "unknown scenario",
            &["--scenario", "paper-fast"],
            "error: unknown scenario `paper-fast` (built-in: paper-smo, paper-step-by-step, compass-gait, rabbit; or give --config FILE.toml)",
        ),
        bad_args(
            "--scenario with --config",
            &[
                "--scenario",
                "paper-smo",
                "--config",
                "scenarios/paper-smo.toml",
            ],
            "error: the argument '--scenario <SCENARIO>' cannot be used with '--config <FILE.toml>'",
        ),
        bad_args(
            "--steps 0",
            &["--steps", "0"],
            "error: --steps 0: must be >= 1",
        ),
        bad_args(
            "--steps too many",
            &["--steps", "100001"],
            "error: --steps 100001: at most 100000",
        ),
        bad_args(
            "--record-every 0",
            &["--record-every", "0"],
            "error: --record-every 0: must be >= 1",
        ),
        bad_args(
            "--feedback true-state --observer smo",
            &["--feedback", "true-state", "--observer", "smo"],
            "error: --feedback true-state and --observer contradict each other (true-state feedback uses no observer)",
        ),
        bad_args(
            "unknown --observer",
            &["--observer", "kalman"],
            // Resolved against the scenario's robot's estimators (the paper's three-link biped by
            // default), whose names come from its registry, so that a registered observer does
            // not change the case.
            &format!(
                "error: --observer `kalman`: not an estimator of three-link (those are {}; or none for true-state feedback)",
                <biped_core::scenario::ObserverSettings as biped_core::observer::registry::EstimatorSettings>::names().join(", ")
            ),
        ),
        case(
            "observability --warmup 0",
            None,
            &["observability", "--warmup", "0", "--out", "out"],
            "error: --warmup 0: must be in [1, 10000] steps",
        ),
        case(
            "observability --warmup unbounded",
            None,
            &[
                "observability",
                "--warmup",
                "18446744073709551615",
                "--out",
                "out",
            ],
            "error: --warmup 18446744073709551615: must be in [1, 10000] steps",
        ),
        case(
            "inspect with a malformed --q",
            None,
            &["inspect", "--q=-2.8798,-2.3562", "--qdot=-1.5,1.5,0"],
            "error: --q `-2.8798,-2.3562`: expected 3 comma-separated numbers (D1,D2,PSI)",
        ),
        case(
            "inspect with a --q that is not a number",
            None,
            &["inspect", "--q=-2.8798,abc,-0.5236", "--qdot=-1.5,1.5,0"],
            "error: --q `-2.8798,abc,-0.5236`: `abc` is not a number",
        ),
        case(
            "inspect with a non-finite velocity",
            None,
            &["inspect", "--q=-2.8798,-2.3562,-0.5236", "--qdot=nan,1.5,0"],
            "error: invalid inspected state component `ddelta1` = NaN: must be finite",
        ),
        case(
            "inspect with a bad --config",
            Some(patched("model", "m2", "-10.0")),
            &[
                "inspect",
                "--q=-2.8798,-2.3562,-0.5236",
                "--qdot=-1.5,1.5,0",
                "--config",
                "bad.toml",
            ],
            "error: bad.toml: [model] invalid parameter `m2` = -10: must be > 0",
        ),
        case(
            "--out naming an existing file",
            None,
            &[
                "simulate",
                "--out",
                "scenarios/paper-smo.toml",
                "--steps",
                "1",
            ],
            "error: --out scenarios/paper-smo.toml: scenarios/paper-smo.toml exists and is not a directory",
        ),
        case(
            "--out under an existing file",
            None,
            &[
                "basin",
                "--grid",
                "1x1x1",
                "--out",
                "scenarios/paper-smo.toml/d",
            ],
            "error: --out scenarios/paper-smo.toml/d: scenarios/paper-smo.toml exists and is not a directory",
        ),
        case(
            "a grid whose size overflows",
            None,
            &["basin", "--grid", "4294967296x4294967296x1", "--out", "out"],
            "error: --grid `4294967296x4294967296x1`: more than 2^64 points, at most 10000000",
        ),
        case(
            "a grid too large to run",
            None,
            &["basin", "--grid", "4000x4000x1", "--out", "out"],
            "error: --grid `4000x4000x1`: 16000000 points, at most 10000000",
        ),
        case(
            "a compass-gait grid whose size overflows",
            None,
            &[
                "basin",
                "--scenario",
                "compass-gait",
                "--grid",
                "4294967296x4294967297",
                "--out",
                "out",
            ],
            "error: --grid `4294967296x4294967297`: more than 2^64 points, at most 10000000",
        ),
        case(
            "scenario with an unknown name",
            None,
            &["scenario", "paper"],
            "error: unknown scenario `paper` (built-in: paper-smo, paper-step-by-step, compass-gait, rabbit)",
        ),
    ]
}

#[test]
fn bad_inputs_exit_2_with_one_exact_message_and_write_nothing() {
    let cases = bad_cases();
    assert!(cases.len() >= 25, "only {} cases", cases.len());
    let mut failures = Vec::new();
    for c in &cases {
        let dir = tempfile::tempdir().unwrap();
        if let Some(text) = &c.file {
            std::fs::write(dir.path().join("bad.toml"), text).unwrap();
        }
        std::fs::create_dir_all(dir.path().join("scenarios")).unwrap();
        std::fs::copy(
            repo_file("scenarios/paper-smo.toml"),
            dir.path().join("scenarios/paper-smo.toml"),
        )
        .unwrap();
        let out = biped(dir.path()).args(&c.args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        let first = stderr.lines().next().unwrap_or("");
        let mut why = Vec::new();
        if out.status.code() != Some(2) {
            why.push(format!("exit code {:?}, expected 2", out.status.code()));
        }
        if first != c.error {
            why.push(format!(
                "stderr line\n    {first}\n  expected\n    {}",
                c.error
            ));
        }
        // Our own refusals are one line; clap's add a usage block after its `error:` line.
        if c.error.contains("--") && !c.error.contains("<") && stderr.lines().count() != 1 {
            why.push(format!("stderr has more than one line: {stderr:?}"));
        }
        if !out.stdout.is_empty() {
            why.push(format!(
                "stdout not empty: {}",
                String::from_utf8_lossy(&out.stdout)
            ));
        }
        if dir.path().join("out").exists() {
            why.push("the output directory was created".into());
        }
        if !why.is_empty() {
            failures.push(format!(
                "{} ({:?}):\n  {}",
                c.what,
                c.args,
                why.join("\n  ")
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} bad-input cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

const STEP_FIELDS: [&str; 12] = [
    "index",
    "t_impact",
    "duration",
    "thetadot1_minus",
    "output_norm_at_impact",
    "max_abs_torque",
    "step_length",
    "psi_error_at_impact",
    "dpsi_error_at_impact",
    "observer_converged_at",
    "controller_converged_at",
    "switched_at",
];

fn run_json(dir: &Path, args: &[&str]) -> Value {
    let out = biped(dir)
        .args(args)
        .assert()
        .success()
        .get_output()
        .clone();
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout of {args:?} is not JSON ({e}): {}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

#[test]
fn simulate_true_state_json_has_three_walking_steps_with_their_fields() {
    let dir = tempfile::tempdir().unwrap();
    let v = run_json(
        dir.path(),
        &[
            "simulate",
            "--scenario",
            "paper-smo",
            "--feedback",
            "true-state",
            "--steps",
            "3",
            "--json",
        ],
    );
    assert_eq!(v["outcome"], "walking");
    assert_eq!(v["feedback"], "true-state");
    assert_eq!(v["steps_completed"], 3);
    let steps = v["steps"].as_array().expect("steps is an array");
    assert_eq!(steps.len(), 3);
    for (i, s) in steps.iter().enumerate() {
        for f in STEP_FIELDS {
            assert!(s.get(f).is_some(), "step {i} has no field `{f}`: {s}");
        }
        assert_eq!(s["index"], i + 1);
        let d = s["duration"].as_f64().unwrap();
        assert!(d > 0.0 && d < 3.0, "duration {d}");
        assert!(s["step_length"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn out_dir_gets_trajectory_and_summary_byte_identical_across_runs() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = Vec::new();
    for run in ["a", "b"] {
        let out = format!("{run}/nested");
        biped(dir.path())
            .args([
                "simulate",
                "--scenario",
                "paper-smo",
                "--steps",
                "2",
                "--out",
                &out,
            ])
            .assert()
            .success();
        let d = dir.path().join(&out);
        let mut names: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        // Atomic writes leave no temporary file behind.
        assert_eq!(names, ["summary.json", "trajectory.csv"], "files in {out}");
        let csv = std::fs::read(d.join("trajectory.csv")).unwrap();
        let json = std::fs::read(d.join("summary.json")).unwrap();
        let header = String::from_utf8_lossy(&csv);
        assert!(
            header.starts_with("t_s,step,ddelta1_rad_per_s,"),
            "{}",
            &header[..40.min(header.len())]
        );
        assert!(header.lines().count() > 10, "trajectory.csv has few rows");
        let summary: Value = serde_json::from_slice(&json).unwrap();
        assert_eq!(summary["outcome"], "walking");
        assert_eq!(summary["steps"].as_array().unwrap().len(), 2);
        bytes.push((csv, json));
    }
    assert!(
        bytes[0].0 == bytes[1].0,
        "trajectory.csv differs between runs"
    );
    assert!(
        bytes[0].1 == bytes[1].1,
        "summary.json differs between runs"
    );
}

#[test]
fn a_gait_that_falls_is_a_result_with_exit_code_0() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("literal.toml"),
        format!("{MINIMAL}[controller]\nepsilon_scaling = \"literal\"\n"),
    )
    .unwrap();
    let v = run_json(
        dir.path(),
        &[
            "simulate",
            "--config",
            "literal.toml",
            "--steps",
            "3",
            "--out",
            "out",
            "--json",
        ],
    );
    let outcome = v["outcome"].as_str().unwrap();
    assert_ne!(outcome, "walking");
    assert_eq!(v["outcome_detail"]["outcome"], outcome);
    assert!(v["steps_completed"].as_u64().unwrap() < 3);
    // A fall is a result: it is written like any other.
    let summary: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("out/summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["outcome"], outcome);
}

#[test]
fn inspect_json_has_the_model_at_the_state() {
    let dir = tempfile::tempdir().unwrap();
    let v = run_json(
        dir.path(),
        &[
            "inspect",
            "--q=-2.8798,-2.3562,-0.5236",
            "--qdot=-1.5,1.5,0",
            "--json",
        ],
    );
    for f in ["D", "C", "B"] {
        let m = v[f]
            .as_array()
            .unwrap_or_else(|| panic!("{f} is not an array"));
        assert_eq!(m.len(), 3, "{f} has 3 rows");
    }
    assert_eq!(v["G"].as_array().unwrap().len(), 3);
    assert_eq!(v["swing_foot"].as_array().unwrap().len(), 2);
    assert!(v["energy"].as_f64().unwrap().is_finite());
    let xp = v["impact"]["x_plus"].as_array().expect("impact.x_plus");
    assert_eq!(xp.len(), 6);
    // D is symmetric.
    let d = &v["D"];
    for i in 0..3 {
        for j in 0..3 {
            let (a, b) = (d[i][j].as_f64().unwrap(), d[j][i].as_f64().unwrap());
            assert!((a - b).abs() <= 1e-12 * a.abs().max(1.0), "D[{i}][{j}]");
        }
    }
}

#[test]
fn scenario_files_equal_the_built_in_scenarios() {
    let dir = tempfile::tempdir().unwrap();
    for name in Scenario::BUILTIN {
        let path = repo_file(&format!("scenarios/{name}.toml"));
        let text = std::fs::read_to_string(&path).unwrap();
        let parsed: Scenario = toml::from_str(&text).unwrap();
        assert_eq!(Some(parsed.clone()), Scenario::builtin(name), "{name}");
        parsed.validate().unwrap();
        let body: String = text
            .lines()
            .skip_while(|l| l.starts_with('#'))
            .map(|l| format!("{l}\n"))
            .collect();
        let out = biped(dir.path())
            .args(["scenario", name])
            .assert()
            .success()
            .get_output()
            .stdout
            .clone();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            body,
            "`biped scenario {name}` differs from scenarios/{name}.toml (regenerate the file)"
        );
    }
    // The compass gait's file is its built-in scenario too.
    let text = std::fs::read_to_string(repo_file("scenarios/compass-gait.toml")).unwrap();
    let parsed: biped_core::scenario::CompassGaitScenario = toml::from_str(&text).unwrap();
    assert_eq!(parsed, biped_core::scenario::CompassGaitScenario::drake());
    parsed.validate().unwrap();
    // And RABBIT's, byte for byte after its comment lines.
    let text = std::fs::read_to_string(repo_file("scenarios/rabbit.toml")).unwrap();
    let parsed: biped_core::scenario::RabbitScenario = toml::from_str(&text).unwrap();
    assert_eq!(parsed, biped_core::scenario::RabbitScenario::rabbit());
    parsed.validate().unwrap();
    let body: String = text
        .lines()
        .skip_while(|l| l.starts_with('#'))
        .map(|l| format!("{l}\n"))
        .collect();
    let out = biped(dir.path())
        .args(["scenario", "rabbit"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    assert_eq!(
        String::from_utf8(out).unwrap(),
        body,
        "regenerate scenarios/rabbit.toml"
    );
}

#[test]
fn config_file_of_the_paper_runs() {
    let dir = tempfile::tempdir().unwrap();
    let path = repo_file("scenarios/paper-smo.toml");
    let v = run_json(
        dir.path(),
        &[
            "simulate",
            "--config",
            path.to_str().unwrap(),
            "--steps",
            "2",
            "--json",
        ],
    );
    assert_eq!(v["scenario"], "paper-smo");
    assert_eq!(v["feedback"], "smo");
    assert_eq!(v["outcome"], "walking");
    assert_eq!(v["steps"].as_array().unwrap().len(), 2);
}

#[test]
fn partial_config_takes_the_paper_defaults() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("partial.toml"), MINIMAL).unwrap();
    let partial = run_json(
        dir.path(),
        &[
            "simulate",
            "--config",
            "partial.toml",
            "--feedback",
            "true-state",
            "--steps",
            "2",
            "--json",
        ],
    );
    assert_eq!(partial["scenario"], "bad");
    assert_eq!(partial["outcome"], "walking");
    // Same initial true state as paper-smo, so the same steps.
    let paper = run_json(
        dir.path(),
        &[
            "simulate",
            "--scenario",
            "paper-smo",
            "--feedback",
            "true-state",
            "--steps",
            "2",
            "--json",
        ],
    );
    assert_eq!(partial["steps"], paper["steps"]);
    let sc: Scenario = toml::from_str(MINIMAL).unwrap();
    assert_eq!(
        Scenario {
            name: "paper-smo".into(),
            description: Scenario::paper_smo().description,
            ..sc
        },
        Scenario::paper_smo()
    );
}

#[test]
fn the_compass_gait_walks_from_the_command_line_and_says_nothing_is_fed_back() {
    let dir = tempfile::tempdir().unwrap();
    let v = run_json(
        dir.path(),
        &[
            "simulate",
            "--scenario",
            "compass-gait",
            "--steps",
            "50",
            "--json",
        ],
    );
    assert_eq!(v["robot"], "compass-gait");
    assert!(
        v["feedback"]
            .as_str()
            .unwrap()
            .contains("nothing to feed back")
    );
    assert_eq!(v["outcome"], "walking");
    let c = &v["limit_cycle"];
    // Drake's cycle (docs/compass-gait.md): period 0.734460621338 s, step 0.535919318795 m.
    assert!(
        (c["period"].as_f64().unwrap() - 0.734460621338).abs() < 1e-9,
        "{c}"
    );
    assert!((c["step_length"].as_f64().unwrap() - 0.535919318795).abs() < 1e-9);
    let speed = c["speed"].as_f64().unwrap();
    assert!(
        (speed - c["step_length"].as_f64().unwrap() / c["period"].as_f64().unwrap()).abs() < 1e-12
    );
    assert_eq!(c["pre_impact_state"].as_array().unwrap().len(), 4);
    let rm = run_json(
        dir.path(),
        &["return-map", "--scenario", "compass-gait", "--json"],
    );
    assert_eq!(rm["dimension"], 3);
    assert!(rm["spectral_radius"].as_f64().unwrap() < 1.0, "{rm}");
    let b = run_json(
        dir.path(),
        &[
            "basin",
            "--scenario",
            "compass-gait",
            "--grid",
            "3x3",
            "--json",
        ],
    );
    assert_eq!(b["points"], 9);
    assert!(
        b["converged"].as_u64().unwrap() >= 1,
        "the cycle's neighbourhood converges: {b}"
    );
}

#[test]
fn every_scenario_file_runs_and_names_a_registered_robot() {
    let dir = tempfile::tempdir().unwrap();
    let robots: Vec<&str> = biped_core::robots::ROBOTS.iter().map(|e| e.name).collect();
    let mut seen = Vec::new();
    for entry in std::fs::read_dir(repo_file("scenarios")).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        let table: toml::Table = toml::from_str(&text).unwrap();
        let robot = table["robot"].as_str().unwrap().to_string();
        assert!(
            robots.contains(&robot.as_str()),
            "{}: {robot}",
            path.display()
        );
        seen.push(robot.clone());
        if robot == "rabbit" {
            // The file walks under its feedback controller (true state: no estimator supports
            // RABBIT yet), and `inspect` evaluates its model.
            let v = run_json(
                dir.path(),
                &[
                    "simulate",
                    "--config",
                    path.to_str().unwrap(),
                    "--steps",
                    "2",
                    "--json",
                ],
            );
            assert_eq!(v["outcome"], "walking", "{}", path.display());
            assert_eq!(v["feedback"], "true-state");
            let v = run_json(
                dir.path(),
                &[
                    "inspect",
                    "--config",
                    path.to_str().unwrap(),
                    "--q=3.1,3.2,-0.1,-0.1,0",
                    "--qdot=0,0,0,0,0",
                    "--json",
                ],
            );
            assert_eq!(v["D"].as_array().unwrap().len(), 5);
            continue;
        }
        let v = run_json(
            dir.path(),
            &[
                "simulate",
                "--config",
                path.to_str().unwrap(),
                "--steps",
                "2",
                "--json",
            ],
        );
        assert_eq!(v["outcome"], "walking", "{}", path.display());
    }
    // Every registered robot has a scenario file.
    for r in robots {
        assert!(seen.iter().any(|s| s == r), "no scenario file for {r}");
    }
}

#[test]
fn commands_and_options_a_passive_robot_lacks_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for (args, needle) in [
        (
            vec!["observability", "--scenario", "compass-gait"],
            "`observability` needs a robot with a controller and an observer",
        ),
        (
            vec!["simulate", "--scenario", "compass-gait", "--friction", "2"],
            "--friction: the compass gait is passive",
        ),
        (
            vec![
                "simulate",
                "--scenario",
                "compass-gait",
                "--observer",
                "smo",
            ],
            "--observer: the compass gait is passive",
        ),
        (
            vec!["basin", "--scenario", "compass-gait", "--grid", "3x3x3"],
            "--grid `3x3x3`: expected a 2-axis grid NSTANCExNSWING",
        ),
    ] {
        let out = biped(dir.path())
            .args(&args)
            .assert()
            .code(2)
            .get_output()
            .clone();
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
    }
}

#[test]
fn inspect_at_q_and_q_plus_two_pi_agree() {
    // Angles have no chart: the model is 2π-periodic in every angle, and ordinary postures
    // (ψ = 0, the stance leg 0.35 rad from vertical: δ1 = -3.49 < -π) are accepted.
    let dir = tempfile::tempdir().unwrap();
    let at = |q: &str| {
        let mut v = run_json(
            dir.path(),
            &[
                "inspect",
                &format!("--q={q}"),
                "--qdot=-1.5,1.5,0.2",
                "--json",
            ],
        );
        // The configuration itself differs by 2π; everything else must agree.
        v.as_object_mut().unwrap().remove("q");
        v
    };
    let tau = std::f64::consts::TAU;
    let a = at("-3.49,-2.36,0");
    let b = at(&format!("{},-2.36,0", -3.49 + tau));
    let close = |x: &Value, y: &Value| {
        let (x, y) = (x.to_string(), y.to_string());
        let nums = |s: &str| -> Vec<f64> {
            s.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
                .filter_map(|t| t.parse().ok())
                .collect()
        };
        let (p, q) = (nums(&x), nums(&y));
        p.len() == q.len()
            && p.iter()
                .zip(&q)
                .all(|(u, v)| (u - v).abs() < 1e-9 * (1.0 + u.abs()))
    };
    // The impact's relabelled state carries the angles as given: compare it modulo 2π apart.
    let strip = |mut v: Value| {
        v["impact"].as_object_mut().unwrap().remove("x_plus");
        v
    };
    assert!(close(&strip(a.clone()), &strip(b.clone())), "{a}\n{b}");
    let (xa, xb) = (&a["impact"]["x_plus"], &b["impact"]["x_plus"]);
    for i in 0..6 {
        let d = xa[i].as_f64().unwrap() - xb[i].as_f64().unwrap();
        let d = (d / tau).round() * tau - d;
        assert!(d.abs() < 1e-9, "x_plus[{i}]: {xa} vs {xb}");
    }
}

#[test]
fn regression_runs_that_never_ended_are_bounded() {
    // Coulomb friction large enough to hold a joint used to make the integrator chatter around
    // zero joint speed for minutes (issue 12: `--friction 10 --steps 3` ran over 9 minutes).
    // With the regularised friction and the work budget every such run ends within seconds,
    // with an outcome.
    let dir = tempfile::tempdir().unwrap();
    for (scenario, feedback, friction) in [
        ("paper-smo", "smo", "10"),
        ("paper-smo", "smo", "50"),
        ("paper-step-by-step", "step-by-step", "50"),
        ("paper-smo", "none", "50"),
    ] {
        let out = biped(dir.path())
            .args([
                "simulate",
                "--scenario",
                scenario,
                "--observer",
                feedback,
                "--friction",
                friction,
                "--steps",
                "3",
                "--json",
            ])
            .timeout(std::time::Duration::from_secs(60))
            .assert()
            .success()
            .get_output()
            .clone();
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(
            v["outcome"].is_string(),
            "{scenario} {feedback} {friction}: {v}"
        );
    }
}

#[test]
fn regression_a_full_disk_on_standard_output_is_an_io_error_not_a_panic() {
    // `--json > /dev/full` used to panic in `println!` with exit 101.
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        return; // not a Linux machine
    };
    let dir = tempfile::tempdir().unwrap();
    for args in [
        vec![
            "simulate",
            "--scenario",
            "paper-smo",
            "--steps",
            "1",
            "--json",
        ],
        vec!["simulate", "--scenario", "compass-gait", "--steps", "1"],
        vec!["scenario", "paper-smo"],
        vec!["return-map", "--scenario", "compass-gait", "--json"],
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_biped"))
            .args(&args)
            .current_dir(dir.path())
            .stdout(full.try_clone().unwrap())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("cannot write to standard output"),
            "{args:?}: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn regression_analyses_without_a_cycle_say_so_instead_of_printing_nan() {
    let dir = tempfile::tempdir().unwrap();
    // Observer 2's return map: its step study disagrees with itself (λ is not smooth at the
    // difference steps' scale), which used to be printed as a spectral radius without a word.
    let rm = run_json(
        dir.path(),
        &[
            "return-map",
            "--scenario",
            "paper-smo",
            "--observer",
            "step-by-step",
            "--json",
        ],
    );
    let warnings = rm["warnings"].as_array().unwrap();
    assert!(
        warnings.iter().any(|w| w
            .as_str()
            .unwrap()
            .contains("depends on the difference step")),
        "{rm}"
    );
    let text = biped(dir.path())
        .args([
            "return-map",
            "--scenario",
            "paper-smo",
            "--observer",
            "step-by-step",
        ])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let text = String::from_utf8(text).unwrap();
    assert!(text.contains("warning:") && !text.contains("NaN"), "{text}");
    // A gait with no cycle (an upright torso: the robot slows at every step and falls): the
    // basin says there is no cycle, with no NaN.
    let sc = biped(dir.path())
        .args(["scenario", "paper-smo"])
        .assert()
        .success();
    let toml = String::from_utf8(sc.get_output().stdout.clone())
        .unwrap()
        .replace("psi_d = -0.5236", "psi_d = -0.1")
        .replace("delta2f = -2.3562", "delta2f = -2.7798");
    std::fs::write(dir.path().join("upright.toml"), toml).unwrap();
    let b = run_json(
        dir.path(),
        &[
            "basin",
            "--config",
            "upright.toml",
            "--grid",
            "1x1x2",
            "--max-steps",
            "3",
            "--json",
        ],
    );
    assert_eq!(b["cycle_found"], false, "{b}");
    assert_eq!(b["converged"], 0);
    let text = biped(dir.path())
        .args([
            "basin",
            "--config",
            "upright.toml",
            "--grid",
            "1x1x2",
            "--max-steps",
            "3",
        ])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let text = String::from_utf8(text).unwrap();
    assert!(
        text.contains("no period-one cycle") && !text.contains("NaN"),
        "{text}"
    );
}

#[test]
fn regression_the_scenario_files_promise_any_key_may_be_omitted() {
    // The files' header says any table or key may be omitted, the defaults being the paper's;
    // an empty file used to fail with "missing field `name`", `name = "x"` alone on `initial`,
    // and `kind = "prop2"` without its threshold although `--singularity prop2` defaults it.
    let dir = tempfile::tempdir().unwrap();
    let steps = |file: &str| {
        std::fs::write(dir.path().join("s.toml"), file).unwrap();
        run_json(
            dir.path(),
            &["simulate", "--config", "s.toml", "--steps", "2", "--json"],
        )["steps"]
            .clone()
    };
    let paper = run_json(
        dir.path(),
        &[
            "simulate",
            "--scenario",
            "paper-smo",
            "--steps",
            "2",
            "--json",
        ],
    )["steps"]
        .clone();
    assert_eq!(steps(""), paper, "an empty file is the paper's scenario");
    assert_eq!(steps("name = \"x\"\n"), paper);
    assert_eq!(
        steps("[initial]\nestimate = [-1.5, 1.5, 0.0, -2.8798, -2.3562, -0.5236]\n"),
        paper
    );
    let prop2 = steps("[observer.smo.singularity]\nkind = \"prop2\"\n");
    let flag = run_json(
        dir.path(),
        &[
            "simulate",
            "--scenario",
            "paper-smo",
            "--singularity",
            "prop2",
            "--steps",
            "2",
            "--json",
        ],
    )["steps"]
        .clone();
    assert_eq!(
        prop2, flag,
        "prop2 without a threshold is --singularity prop2"
    );
}

#[test]
fn rabbit_is_inspected_and_every_command_needing_an_estimator_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    // A pre-impact state: the swing foot on the ground 0.486 m ahead, coming down
    // (docs/decisions.md section 23).
    let q = "--q=2.9415926535897934,3.5915926535897933,-0.02,-0.08540767431193519,-0.1";
    let v = run_json(
        dir.path(),
        &[
            "inspect",
            "--scenario",
            "rabbit",
            q,
            "--qdot=-1.2,0.8,0,0.3,0",
            "--json",
        ],
    );
    let d = v["D"].as_array().unwrap();
    assert_eq!(d.len(), 5);
    for i in 0..5 {
        assert_eq!(d[i].as_array().unwrap().len(), 5);
        for j in 0..5 {
            let (a, b) = (d[i][j].as_f64().unwrap(), d[j][i].as_f64().unwrap());
            assert!((a - b).abs() <= 1e-12 * a.abs().max(1.0), "D[{i}][{j}]");
        }
    }
    let b = v["B"].as_array().unwrap();
    assert_eq!((b.len(), b[0].as_array().unwrap().len()), (5, 4));
    assert_eq!(v["G"].as_array().unwrap().len(), 5);
    assert_eq!(v["C"].as_array().unwrap().len(), 5);
    assert!(v["swing_foot_height"].as_f64().unwrap().abs() < 1e-12);
    assert!((v["swing_foot"][0].as_f64().unwrap() - 0.4858).abs() < 1e-4);
    let e = v["energy"].as_f64().unwrap();
    let (t, p) = (
        v["kinetic_energy"].as_f64().unwrap(),
        v["potential_energy"].as_f64().unwrap(),
    );
    assert!((e - t - p).abs() < 1e-9);
    let imp = &v["impact"];
    assert_eq!(imp["x_plus"].as_array().unwrap().len(), 10);
    assert_eq!(imp["feasible"], true);
    assert!(imp["impulse"][1].as_f64().unwrap() > 0.0);
    assert!((imp["friction_ratio"].as_f64().unwrap() - 0.711).abs() < 1e-3);
    // The wrong number of coordinates is refused with RABBIT's.
    let out = biped(dir.path())
        .args([
            "inspect",
            "--scenario",
            "rabbit",
            "--q=1,2,3",
            "--qdot=1,2,3",
        ])
        .assert()
        .code(2)
        .get_output()
        .clone();
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("expected 5 comma-separated numbers (D1,D2,K1,K2,PSI)"),
        "{err}"
    );
    // Every command that needs an estimator: refused by name, exit 2, one line, nothing written.
    for cmd in [vec!["observability"], vec!["bench"]] {
        let mut args = cmd.clone();
        args.extend(["--scenario", "rabbit"]);
        let out = biped(dir.path())
            .args(&args)
            .assert()
            .code(2)
            .get_output()
            .clone();
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(
            err.contains(&format!("`{}` is not implemented for rabbit", cmd[0])),
            "{args:?}: {err}"
        );
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(out.stdout.is_empty());
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    // A file naming only its robot is FROST's RABBIT; a bad or unknown key is refused by name.
    std::fs::write(dir.path().join("r.toml"), "robot = \"rabbit\"\n").unwrap();
    let custom = run_json(
        dir.path(),
        &[
            "inspect",
            "--config",
            "r.toml",
            q,
            "--qdot=-1.2,0.8,0,0.3,0",
            "--json",
        ],
    );
    assert_eq!(custom["D"], v["D"]);
    for (text, needle) in [
        (
            "robot = \"rabbit\"\n[model]\nshin_mass = -3.2\n",
            "r.toml: [model] invalid parameter `shin_mass` = -3.2: must be > 0",
        ),
        (
            "robot = \"rabbit\"\n[model]\nshank_mass = 3.2\n",
            "unknown field `shank_mass`",
        ),
    ] {
        std::fs::write(dir.path().join("r.toml"), text).unwrap();
        let out = biped(dir.path())
            .args([
                "inspect",
                "--config",
                "r.toml",
                "--q=0,0,0,0,0",
                "--qdot=0,0,0,0,0",
            ])
            .assert()
            .code(2)
            .get_output()
            .clone();
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(err.contains(needle), "{err}");
    }
}

#[test]
fn biped_gait_regenerates_rabbits_scenario_and_reports_its_constraints() {
    let dir = tempfile::tempdir().unwrap();
    // The built-in scenario's gait is this command's output at 0.7 m/s, byte for byte.
    let out = biped(dir.path())
        .args(["gait", "--scenario", "rabbit", "--speed", "0.7"])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let text = std::fs::read_to_string(repo_file("scenarios/rabbit.toml")).unwrap();
    let body: String = text
        .lines()
        .skip_while(|l| l.starts_with('#'))
        .map(|l| format!("{l}\n"))
        .collect();
    assert_eq!(
        String::from_utf8(out).unwrap(),
        body,
        "regenerate scenarios/rabbit.toml"
    );
    let v = run_json(
        dir.path(),
        &[
            "gait",
            "--config",
            repo_file("scenarios/rabbit.toml").to_str().unwrap(),
            "--json",
        ],
    );
    assert!(
        (v["speed"].as_f64().unwrap() - 0.7).abs() <= 1e-3 + 1e-9,
        "{v}"
    );
    for c in v["constraints"].as_array().unwrap() {
        assert!(c[1].as_f64().unwrap() >= -1e-9, "{c}");
    }
    assert!(v["friction_ratio"].as_f64().unwrap() <= 0.6 + 1e-9);
    assert!(v["impulse"][1].as_f64().unwrap() > 0.0);
    assert!(v["max_torque"].as_f64().unwrap() <= 150.0);
    assert!(v["slope"].as_f64().unwrap() < 1.0);
    assert_eq!(v["gait"]["free"].as_array().unwrap().len(), 3);
    // Refusals: a speed outside the range, a robot without virtual constraints.
    for (args, needle) in [
        (
            vec!["gait", "--scenario", "rabbit", "--speed", "1.2"],
            "--speed 1.2: must be within 0.5-1.0 m/s",
        ),
        (
            vec!["gait", "--scenario", "paper-smo"],
            "`gait` finds a hybrid-zero-dynamics gait for RABBIT",
        ),
        (
            vec!["gait", "--scenario", "compass-gait"],
            "`gait` finds a hybrid-zero-dynamics gait for RABBIT",
        ),
    ] {
        let out = biped(dir.path())
            .args(&args)
            .assert()
            .code(2)
            .get_output()
            .clone();
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(out.stdout.is_empty());
    }
}
