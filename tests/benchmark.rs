//! `biped benchmark`: deterministic bytes whatever the threads and the shards, and the
//! physics of its cells (issue 13, item 5).

#[path = "support/csv_units.rs"]
mod csv_units;

use assert_cmd::Command;
use std::path::Path;

fn biped(dir: &Path, threads: &str) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_biped"));
    c.current_dir(dir).env("RAYON_NUM_THREADS", threads);
    c
}

const OUTPUTS: [&str; 3] = ["benchmark.json", "benchmark.csv", "benchmark-runs.csv"];

fn read(dir: &Path) -> Vec<Vec<u8>> {
    OUTPUTS
        .iter()
        .map(|f| std::fs::read(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}")))
        .collect()
}

#[test]
fn the_benchmark_is_byte_identical_across_threads_and_shards() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    biped(d, "1")
        .args(["benchmark", "--quick", "--out", "one"])
        .assert()
        .success();
    biped(d, "2")
        .args(["benchmark", "--quick", "--out", "two"])
        .assert()
        .success();
    for k in ["1/2", "2/2"] {
        biped(d, "2")
            .args([
                "benchmark",
                "--quick",
                "--shard",
                k,
                "--out",
                &format!("s{}", &k[..1]),
            ])
            .assert()
            .success();
    }
    biped(d, "2")
        .args(["merge", "s1", "s2", "--out", "merged"])
        .assert()
        .success();
    let one = read(&d.join("one"));
    assert_eq!(one, read(&d.join("two")), "1 thread against 2");
    assert_eq!(one, read(&d.join("merged")), "whole against merged shards");
    // A shard given twice is refused, not counted twice.
    biped(d, "2")
        .args(["merge", "s1", "s1", "--out", "bad"])
        .assert()
        .code(2);
    // The cells: every registered estimator appears, and on ideal sensors and the nominal
    // plant the true-state reference walks (a cell with no reference has no cycle offset).
    let cells = String::from_utf8(one[1].clone()).unwrap();
    // Issue 12, item 11: every column names its unit (tests/csv_units.rs).
    csv_units::check_header("benchmark.csv", &cells);
    csv_units::check_header("benchmark-runs.csv", std::str::from_utf8(&one[2]).unwrap());
    for e in <biped_core::scenario::ObserverSettings as biped_core::observer::registry::EstimatorSettings>::names() {
        assert!(
            cells.lines().any(|l| l.starts_with(&format!("{e},"))),
            "{e}\n{cells}"
        );
    }
    let json: serde_json::Value = serde_json::from_slice(&one[0]).unwrap();
    let runs = json["runs"].as_array().unwrap();
    assert!(
        runs.iter().all(|r| r["reference_thetadot1"].is_number()),
        "every plant of the quick matrix walks on the true state"
    );
}

#[test]
fn the_real_robot_command_works_for_every_registered_estimator_and_the_true_state() {
    // Issue 13: `simulate --observer NAME --encoder-counts 4096 --model-error 0.05 --friction
    // 0.5 --guard contact --seed K --steps 60 --json` for every registered NAME (a few steps
    // here), with `--velocities differentiated` (no tachometer) for the estimators that read
    // velocities (the others refuse it: issue 22), and `--feedback true-state` on the same
    // plant gives the reference walk.
    let dir = tempfile::tempdir().unwrap();
    let plant = [
        "--model-error",
        "0.05",
        "--friction",
        "0.5",
        "--guard",
        "contact",
        "--seed",
        "3",
        "--steps",
        "4",
        "--json",
    ];
    for e in biped_core::scenario::OBSERVERS {
        let name = e.name;
        let mut args = vec!["simulate", "--observer", name, "--encoder-counts", "4096"];
        if e.measures == biped_core::observer::registry::Measures::JointAnglesAndVelocities {
            args.extend_from_slice(&["--velocities", "differentiated"]);
        }
        args.extend_from_slice(&plant);
        let out = biped(dir.path(), "2").args(&args).assert().success();
        let v: serde_json::Value = serde_json::from_slice(&out.get_output().stdout).unwrap();
        assert!(v["outcome"].is_string(), "{name}: {v}");
        assert_eq!(v["feedback"], name);
    }
    let mut args = vec!["simulate", "--feedback", "true-state"];
    args.extend_from_slice(&plant);
    let out = biped(dir.path(), "2").args(&args).assert().success();
    let v: serde_json::Value = serde_json::from_slice(&out.get_output().stdout).unwrap();
    assert_eq!(v["outcome"], "walking", "{v}");
    assert_eq!(v["steps_completed"], 4);
}
