//! CLI tests of RABBIT's closed loop (issue 16 item 3): `simulate`, `return-map`, `poincare`
//! and `basin` on `--scenario rabbit` with true-state feedback, their refusals (an observer:
//! an estimator RABBIT lacks; bad scenario values, named), the bytes, and every RABBIT estimator
//! walking on encoders.

use assert_cmd::Command;
use serde_json::Value;
use std::path::Path;

fn biped(dir: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_biped"));
    c.current_dir(dir);
    c
}

fn run_json(dir: &Path, args: &[&str]) -> (Value, Vec<u8>) {
    let out = biped(dir)
        .args(args)
        .assert()
        .success()
        .get_output()
        .clone();
    let v = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{args:?}: {e}: {}", String::from_utf8_lossy(&out.stdout)));
    (v, out.stdout)
}

/// A refusal: exit 2, one `error:` line containing every needle, nothing on stdout.
fn refused(dir: &Path, args: &[&str], needles: &[&str]) {
    let out = biped(dir).args(args).assert().code(2).get_output().clone();
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    assert!(err.starts_with("error: "), "{err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in {err}");
    }
    assert!(out.stdout.is_empty(), "{args:?}");
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn simulate_walks_rabbit_60_steps_and_reports_its_gait() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "simulate",
        "--scenario",
        "rabbit",
        "--feedback",
        "true-state",
        "--steps",
        "60",
        "--json",
    ];
    let (v, bytes) = run_json(dir.path(), &args);
    assert_eq!(v["robot"], "rabbit");
    assert_eq!(v["feedback"], "true-state");
    assert_eq!(v["outcome"], "walking");
    assert_eq!(v["steps_completed"], 60);
    assert_eq!(v["steps"].as_array().unwrap().len(), 60);
    let gait = v["gait"].as_array().unwrap();
    assert_eq!(gait.len(), 60);
    for g in gait {
        let (t, l, s) = (
            f(&g["period_s"]),
            f(&g["step_length_m"]),
            f(&g["speed_m_per_s"]),
        );
        assert!((s - l / t).abs() < 1e-12);
    }
    let o = &v["overall"];
    assert_eq!(o["steps"], 60);
    assert!((f(&o["mean_speed_m_per_s"]) - f(&o["distance_m"]) / f(&o["time_s"])).abs() < 1e-12);
    // The walk settles on the optimised gait's orbit (0.699 m/s), to the sampling's error.
    let c = &v["limit_cycle"];
    let z = &v["zero_dynamics_orbit"];
    assert!(
        (f(&c["speed"]) - f(&z["speed_m_per_s"])).abs() < 1e-4,
        "{c} vs {z}"
    );
    assert!((f(&c["period"]) - f(&z["period_s"])).abs() < 1e-4);
    assert!((f(&c["step_length"]) - f(&z["step_length_m"])).abs() < 2e-5);
    assert!((f(&z["speed_m_per_s"]) - 0.699).abs() < 1e-3);
    assert!(v["fingerprint"].as_str().unwrap().starts_with("sha256:"));
    // The same bytes again.
    let (_, again) = run_json(dir.path(), &args);
    assert_eq!(bytes, again);
    // The text form and the files.
    let out = biped(dir.path())
        .args([
            "simulate",
            "--scenario",
            "rabbit",
            "--steps",
            "3",
            "--out",
            "run",
        ])
        .assert()
        .success()
        .get_output()
        .stdout
        .clone();
    let text = String::from_utf8(out).unwrap();
    assert!(text.contains("overall: 3 steps"), "{text}");
    assert!(
        text.contains("the gait's zero-dynamics orbit: period 0.632394 s"),
        "{text}"
    );
    let csv = std::fs::read_to_string(dir.path().join("run/trajectory.csv")).unwrap();
    assert!(csv.starts_with("t_s,step,ddelta1_rad_per_s,"), "{csv:.80}");
    assert!(
        csv.lines()
            .next()
            .unwrap()
            .contains("torque_knee2_N_m,y1_rad")
    );
    let summary: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("run/summary.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["steps_completed"], 3);
}

#[test]
fn rabbit_refuses_an_observer_it_lacks_and_bad_settings_by_name() {
    let dir = tempfile::tempdir().unwrap();
    // λ, the basin and `return-map` take an estimator, as on the three-link robot (issue 22;
    // tests/basin.rs). In the return map the estimation error joins the map's coordinates (19
    // of them with the EKF; about 3 minutes, so not run here: spectral radius 0.620918, the
    // zero dynamics' δ², the error's eigenvalues below 1.1e-4).
    // A three-link observer RABBIT has no version of.
    refused(
        dir.path(),
        &[
            "simulate",
            "--scenario",
            "rabbit",
            "--observer",
            "step-by-step",
        ],
        &[
            "--observer `step-by-step`",
            "not an estimator of rabbit (those are smo, high-gain, ekf, ekf-geometry; or none for true-state feedback)",
        ],
    );
    refused(
        dir.path(),
        &["simulate", "--scenario", "rabbit", "--feedback", "estimate"],
        &["--feedback estimate", "choose one with --observer"],
    );
    refused(
        dir.path(),
        &["simulate", "--scenario", "rabbit", "--noise", "0.01"],
        &["--noise", "no effect with true-state feedback"],
    );
    // A plant off the model (issue 22: `[plant]` is every robot's): the seed draws its signs,
    // so it is kept on the true state, and the scenario as run records the plant.
    let (v, _) = run_json(
        dir.path(),
        &[
            "simulate",
            "--scenario",
            "rabbit",
            "--model-error",
            "0.05",
            "--seed",
            "2",
            "--steps",
            "3",
            "--json",
        ],
    );
    assert_eq!(v["outcome"], "walking", "{}", v["outcome_detail"]);
    let (nominal, _) = run_json(
        dir.path(),
        &["simulate", "--scenario", "rabbit", "--steps", "3", "--json"],
    );
    assert_ne!(v["steps"][2]["duration"], nominal["steps"][2]["duration"]);
    assert_ne!(v["fingerprint"], nominal["fingerprint"]);
    refused(
        dir.path(),
        &["simulate", "--scenario", "rabbit", "--model-error", "1.5"],
        &["plant.model_error", "must be in [0, 1)"],
    );
    refused(
        dir.path(),
        &[
            "poincare",
            "--scenario",
            "rabbit",
            "--from",
            "-1",
            "--to",
            "0.5",
        ],
        &["--to 0.5", "both must be negative"],
    );
    refused(
        dir.path(),
        &["basin", "--scenario", "rabbit", "--grid", "2x2"],
        &["--grid `2x2`", "NPSIxNDPSIxNTHETA"],
    );
    // The built-in scenario's file with one value changed.
    let file = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/rabbit.toml"),
    )
    .unwrap();
    let with = |from: &str, to: &str| {
        assert!(file.contains(from), "{from}");
        file.replace(from, to)
    };
    let offset = "offset = [0.3, -0.5, 0.5, 0.0, -0.3, -0.05, -0.05, 0.0, 0.05]";
    for (text, needles) in [
        (
            with("alpha = 0.9", "alpha = 1.5"),
            vec!["r.toml: [controller]", "`alpha` = 1.5", "(0, 1)"],
        ),
        // The gait's own checks hold for every run, not only for `gait` (issue 22): a run
        // derives the zero dynamics from them.
        (
            with("nodes = 60", "nodes = 0"),
            vec!["`gait.nodes` = 0", "must be in [4, 10000]"],
        ),
        (
            with("nodes = 60", "nodes = 10000000"),
            vec!["`gait.nodes` = 10000000", "must be in [4, 10000]"],
        ),
        (
            with("epsilon = 20.0", "epsilon = -2.0"),
            vec!["r.toml: [controller]", "`epsilon` = -2"],
        ),
        (
            with("sample_rate = 10000.0", "sample_rate = 0.0"),
            vec!["r.toml: [simulation]", "`sample_rate` = 0"],
        ),
        (
            with(offset, "offset = [0.0, 1.0]"),
            vec!["r.toml", "initial.offset"],
        ),
        (
            with(offset, "ofset = [0.0]"),
            vec!["r.toml", "unknown field `ofset`"],
        ),
        (
            // A push that puts the hip under the ground is no initial state.
            with(
                offset,
                "offset = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]",
            ),
            vec!["r.toml: [initial]", "`offset`", "below the ground"],
        ),
        (
            // The whole robot turned backwards about its stance foot: the swing knee is more
            // than a shin above the ground, so no posture has the swing foot down.
            with(
                offset,
                "offset = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.05]",
            ),
            vec![
                "r.toml: [initial]",
                "`offset`",
                "above the ground: no double-support posture",
            ],
        ),
        (
            // A scenario without a gait has nothing for the feedback to hold.
            "robot = \"rabbit\"\n".to_string(),
            vec!["scenario `custom`", "[gait] is missing"],
        ),
    ] {
        std::fs::write(dir.path().join("r.toml"), &text).unwrap();
        refused(
            dir.path(),
            &["simulate", "--config", "r.toml"],
            &needles.iter().map(|s| &**s).collect::<Vec<_>>(),
        );
    }
    // Nothing was written by any refusal.
    let files: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(files, vec![std::ffi::OsString::from("r.toml")]);
}

#[test]
fn return_map_poincare_and_basin_run_on_rabbit() {
    let dir = tempfile::tempdir().unwrap();
    // The full return map: exponentially stable, its one non-zero eigenvalue the zero
    // dynamics' δ².
    let (r, _) = run_json(
        dir.path(),
        &["return-map", "--scenario", "rabbit", "--json"],
    );
    assert_eq!(r["outcome"], "fixed-point", "{r}");
    assert_eq!(r["dimension"], 9);
    let radius = f(&r["spectral_radius"]);
    assert!(radius < 1.0 && (radius - 0.6207).abs() < 1e-3, "{radius}");
    // λ from the loop beside the zero dynamics' λ.
    let (p, _) = run_json(
        dir.path(),
        &[
            "poincare",
            "--scenario",
            "rabbit",
            "--from",
            "-1.6",
            "--to",
            "-1.2",
            "--points",
            "3",
            "--json",
        ],
    );
    assert_eq!(p["feedback"], "true-state");
    assert!(f(&p["fixed_point_difference"]) < 5e-5, "{p}");
    assert!(f(&p["slope_difference"]) < 2e-3, "{p}");
    assert!((f(&p["zero_dynamics"]["slope"]) - 0.6207).abs() < 1e-3);
    assert_eq!(p["stable"], true);
    // The basin on three stance-leg rates at the gait's torso: the cycle's neighbourhood
    // converges, a step too slow to pass mid-stance does not.
    let (b, bytes) = run_json(
        dir.path(),
        &[
            "basin",
            "--scenario",
            "rabbit",
            "--grid",
            "1x1x3",
            "--max-steps",
            "15",
            "--json",
            "--out",
            "b",
        ],
    );
    assert_eq!(b["points"], 3);
    assert_eq!(b["grid"]["dims"], serde_json::json!([1, 1, 3]));
    assert!((f(&b["cycle_thetadot1"]) + 1.4096).abs() < 1e-3);
    let csv = std::fs::read_to_string(dir.path().join("b/basin.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 3);
    // θ̇⁻ = -1.75 rad/s (the middle) reaches the cycle; -0.5 rad/s does not walk.
    assert!(rows[1].contains(",1,"), "{csv}");
    assert!(rows[2].contains(",0,"), "{csv}");
    assert!(!rows[2].ends_with("walking"), "{csv}");
    let (_, again) = run_json(
        dir.path(),
        &[
            "basin",
            "--scenario",
            "rabbit",
            "--grid",
            "1x1x3",
            "--max-steps",
            "15",
            "--json",
        ],
    );
    assert_eq!(bytes, again);
}

#[test]
fn every_rabbit_estimator_feeds_the_loop_and_the_ekf_walks_on_encoders() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["smo", "high-gain", "ekf", "ekf-geometry"] {
        let (v, _) = run_json(
            dir.path(),
            &[
                "simulate",
                "--scenario",
                "rabbit",
                "--observer",
                name,
                "--steps",
                "3",
                "--sample-rate",
                "1000",
                "--json",
            ],
        );
        assert_eq!(v["feedback"], name);
        assert_eq!(v["outcome"], "walking", "{name}: {}", v["outcome_detail"]);
        // Started 0.105 rad off on the torso (IV.2.1's error), the estimate has joined the
        // robot by the third impact.
        let e = v["steps"][2]["psi_error_at_impact"].as_f64().unwrap();
        assert!(e.abs() < 1e-3, "{name}: e_psi at the third impact {e}");
    }
    // No tachometer, 4096 counts and 1e-5 rad of noise: the EKF still walks.
    let (v, _) = run_json(
        dir.path(),
        &[
            "simulate",
            "--scenario",
            "rabbit",
            "--observer",
            "ekf",
            "--encoder-counts",
            "4096",
            "--noise",
            "1e-5",
            "--steps",
            "6",
            "--sample-rate",
            "1000",
            "--json",
        ],
    );
    assert_eq!(v["outcome"], "walking", "{}", v["outcome_detail"]);
    assert_eq!(v["steps_completed"], 6);
    let e = v["steps"][5]["psi_error_at_impact"].as_f64().unwrap();
    assert!(e.abs() < 1e-2, "e_psi at the sixth impact {e}");
}

#[test]
fn benchmark_ranks_rabbit_s_estimators_on_its_sensors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("bench");
    // The robot is the scenario's, as in every command (issue 22).
    let (v, bytes) = run_json(
        dir.path(),
        &[
            "benchmark",
            "--scenario",
            "rabbit",
            "--quick",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let cells = v["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 4 * 5, "every estimator on every grade");
    let cell = |e: &str, g: &str| {
        cells
            .iter()
            .find(|c| c["estimator"] == e && c["grade"] == g)
            .unwrap_or_else(|| panic!("no cell {e} {g}"))
    };
    // Issue 13's goal 1 on RABBIT: no tachometer, 4096 counts and noise, the EKFs walk with
    // θ̇⁻ within 1e-2 rad/s of the true-state cycle.
    for e in ["ekf", "ekf-geometry"] {
        for g in [
            "16384 counts",
            "4096 counts",
            "1024 counts",
            "4096 + 1e-5 rad",
        ] {
            let c = cell(e, g);
            assert_eq!(c["walks"], 1, "{e} {g}: {c}");
            assert!(
                c["max_cycle_offset"].as_f64().unwrap() < 1e-2,
                "{e} {g}: {c}"
            );
        }
    }
    // Observer 1 needs exact rates: it walks on ideal sensors and falls on encoders.
    assert_eq!(cell("smo", "ideal")["walks"], 1);
    assert_eq!(cell("smo", "4096 counts")["walks"], 0);
    assert!(cell("smo", "4096 counts")["first_failure"].is_string());
    let csv = std::fs::read_to_string(out.join("rabbit-benchmark.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 20);
    assert!(out.join("rabbit-benchmark.json").exists());
    refused(
        dir.path(),
        &["benchmark", "--robot", "kangaroo"],
        &["--robot kangaroo", "three-link and rabbit"],
    );
    refused(
        dir.path(),
        &["benchmark", "--scenario", "rabbit", "--resume"],
        &["--resume", "not sharded or checkpointed"],
    );
    // `--robot` stays as an alias of the robot's built-in scenario, and says so.
    let alias = biped(dir.path())
        .args(["benchmark", "--robot", "rabbit", "--quick", "--json"])
        .assert()
        .success()
        .get_output()
        .clone();
    assert_eq!(alias.stdout, bytes);
    assert!(
        String::from_utf8_lossy(&alias.stderr)
            .contains("note: --robot rabbit is --scenario rabbit")
    );
}
